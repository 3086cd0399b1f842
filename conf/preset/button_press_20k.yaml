# @package _global_
# MetaWorld button-press-v3 with 20,000 preference queries over 1M env steps (metaworld_1m.yaml):
# 200 sessions of 100 asked for, 199 fit in 1M steps (the first at 10,000): 19,900 queries are asked. Any method:
#   python -m pref_torchrl preset=button_press_20k method=hybrid seed=0
#   python -m pref_torchrl -m preset=button_press_20k method=hybrid,pebble_disagreement,seqrank_root 'seed=range(10)' hydra/launcher=slurm_gpu
defaults:
  - metaworld_1m
  - override /env: button_press
  - _self_
feedback:
  budget: 20000
