# CartPole segments from a balancing controller that takes a random action with probability
# e/(episodes-1) in episode e; made once, then cached in the pool format under cache_dir
label: cartpole           # names the run directories and result rows
name: cartpole            # cartpole | metaworld | navigation | path (then path is required)
path: null                # a pool written by pref_torchrl.pools.save_pool
task: null                # metaworld only
behaviour: noise_ladder   # noise_ladder (random action w.p. e/(episodes-1)) | graded (pref_torchrl.pools.graded)
max_level: 1.0            # graded only: the most degraded level of the ladder (0..1)
min_return_quantile: 0.0   # drop segments whose true return is below this quantile of the pool's (0: keep all)
episodes: 100             # controller noise levels 0..1, one episode each
random_episodes: 0        # metaworld only: extra episodes of uniform random actions
horizon: 200
segment_length: 50
stride: 5                 # a window every 5 steps: segments that straddle the fall fill the middle strata
max_per_bin: 60           # at most this many segments per tenth of the return range (null: keep all)
cache_dir: ${oc.env:HOME}/.cache/pref_torchrl/pools
