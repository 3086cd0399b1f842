# @package _global_
# CartPole SAC from preferences under the reward benchmark's protocol: the same reward
# model trained the same way for every method (3 x 64 members, exactly 100 gradient steps per
# update, warm-started; no early stop), ties answered "equal" (the teacher presets' default),
# 100 queries in 10 sessions of 10, an evaluation every 1,000 frames. The agent is sized for
# CartPole (2 x 64 SAC networks) so that five seeds of one method run within an hour on a 2-core
# machine; it keeps the trainer's phases (1000 random steps, 2000 entropy warm-up steps).
#   python -m pref_torchrl preset=cartpole_online method=ranked_insertion seed=0
defaults:
  - override /env: cartpole
  - _self_
total_frames: 15000
feedback:
  budget: 100
  query_every: 1000
  queries_per_session: 10
eval:
  every: 1000
reward_model:
  lr: 1.0e-3
  batch_size: 512
  max_steps: 100
  target_accuracy: null
  num_cells: [64, 64, 64]
agent:
  hidden: [64, 64]
