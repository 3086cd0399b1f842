# @package _global_
# MetaWorld door-open-v3 with 4,000 preference queries over 1M env steps (metaworld_1m.yaml):
# 40 sessions of 100, the last at 205,000 steps. Any method:
#   python -m pref_torchrl preset=door_open_4k method=hybrid seed=0
#   python -m pref_torchrl -m preset=door_open_4k method=hybrid,pebble_disagreement,seqrank_root 'seed=range(10)' hydra/launcher=slurm_gpu
defaults:
  - metaworld_1m
  - override /env: door_open
  - _self_
feedback:
  budget: 4000
