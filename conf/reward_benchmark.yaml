# The reward-learning benchmark (no RL): python launch/reward_benchmark.py [-m] method=...,... seed=...
defaults:
  - method: hybrid
  - teacher: oracle
  - _self_

seed: 0
pool:
  name: cartpole            # cartpole | navigation | path (then pool.path is required)
  path: null                # a pool written by pref_torchrl.envs.pools.save_pool
  episodes: 40              # cartpole: controller noise levels 0..1, one episode each
  horizon: 200
  segment_length: 50
  stride: 10                # cartpole: a window every 10 steps (segments that contain the fall)
  cache_dir: ${oc.env:HOME}/.cache/pref_torchrl/pools
budget: 100                 # teacher queries
update_every: 10            # queries between ensemble updates (= evaluations)
num_candidates: 50          # M
eval_size: 100              # held-out, stratified by true return
eval_bins: 10
min_labels_for_auto: 10
calibration: none
reward_model:
  lr: 3.0e-4
  batch_size: 512
  max_steps: 50              # per update; PEBBLE-style pair sets with tied returns never reach 97% and would train to the cap
  target_accuracy: 0.97

hydra:
  job:
    chdir: true
  sweep:
    dir: multirun/reward_benchmark/${now:%Y-%m-%d_%H-%M-%S}
