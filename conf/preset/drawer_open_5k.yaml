# @package _global_
# MetaWorld drawer-open-v3 with 5,000 preference queries over 1M env steps (metaworld_1m.yaml):
# 50 sessions of 100, the last at 255,000 steps. Any method:
#   python -m pref_torchrl preset=drawer_open_5k method=hybrid seed=0
#   python -m pref_torchrl -m preset=drawer_open_5k method=hybrid,pebble_disagreement,seqrank_root 'seed=range(10)' hydra/launcher=slurm_gpu
defaults:
  - metaworld_1m
  - override /env: drawer_open
  - _self_
feedback:
  budget: 5000
