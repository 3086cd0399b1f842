# @package _global_
# SeqRank root pairwise (Hwang et al. 2023) on MetaWorld door-open with 10K feedback: PEBBLE's
# settings (see pebble_button_press_10k) with the root-pairwise defender and a random challenger,
# training on the transitive closure. Its paper: 97.8% success vs 77.9% for pairwise.
#   python -m pref_torchrl preset=seqrank_root_door_open_10k
defaults:
  - pebble_button_press_10k
  - override /env: door_open
  - override /method: seqrank_root
  - _self_
method:
  num_members: 3
