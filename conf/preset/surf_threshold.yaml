# @package _global_
# SURF-style confidence pseudo-labels (alinlab/SURF) in our defender-challenger loop: a pair is
# labelled without asking when the predicted preference P = sigmoid(mu_a - mu_b) >= 0.95, i.e.
# |mu_a - mu_b| >= ln(0.95 / 0.05) = 2.944 (SURF thresholds each member; we threshold the
# ensemble mean). The thesis's foil for UCB/LCB, which uses the spread instead.
#   python -m pref_torchrl preset=surf_threshold
defaults:
  - override /method: threshold
  - _self_
method:
  gamma: 2.944
reward_model:   # the trainer's earlier defaults (PEBBLE's network and early stop), as the thesis ran
  lr: 3.0e-4
  max_steps: 300
  target_accuracy: 0.97
  num_cells: [256, 256, 256]
