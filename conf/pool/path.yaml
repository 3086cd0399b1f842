# your own data: a directory written by pref_torchrl.pools.save_pool (pool.path=...)
defaults:
  - cartpole
  - _self_
label: path
name: path
path: ???
max_per_bin: null
