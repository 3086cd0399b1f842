# @package _global_
# MetaWorld drawer-open-v3 with 10,000 preference queries over 1M env steps (metaworld_1m.yaml):
# 100 sessions of 100, the last at 505,000 steps. Any method:
#   python -m pref_torchrl preset=drawer_open_10k method=hybrid seed=0
#   python -m pref_torchrl -m preset=drawer_open_10k method=hybrid,pebble_disagreement,seqrank_root 'seed=range(10)' hydra/launcher=slurm_gpu
defaults:
  - metaworld_1m
  - override /env: drawer_open
  - _self_
feedback:
  budget: 10000
