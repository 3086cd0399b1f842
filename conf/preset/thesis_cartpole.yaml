# @package _global_
# The thesis's defaults (chapter 4): hybrid with K=5, beta=3, M=50 candidates, root defender,
# epsilon 0.1, defender reset every 50 comparisons; CartPole, 100 queries, 2000 entropy warm-up steps.
#   python -m pref_torchrl preset=thesis_cartpole
defaults:
  - override /env: cartpole
  - override /method: hybrid
  - _self_
warmup_steps: 2000
feedback:
  budget: 100
  num_candidates: 50
method:
  num_members: 5
  beta: 3.0
  epsilon: 0.1
  reset_every: 50
reward_model:   # the trainer's earlier defaults (PEBBLE's network and early stop), as the thesis ran
  lr: 3.0e-4
  max_steps: 300
  target_accuracy: 0.97
  num_cells: [256, 256, 256]
