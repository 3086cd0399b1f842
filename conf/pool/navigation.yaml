# the 2-D navigation toy pool (400 segments, true reward -||s - goal||): seconds per run
defaults:
  - cartpole
  - _self_
label: navigation
name: navigation
segment_length: 10
max_per_bin: null
