# @package _global_
# Pendulum swing-up SAC from preferences, the online twin of cartpole_online: the
# benchmark's reward protocol (the trainer's defaults), 100 queries in 10 sessions of 10 (one every
# 1,000 frames after the 1,000 random and 2,000 entropy warm-up steps), ties answered "equal", an
# evaluation (5 episodes) every 1,000 frames. SAC with 2 x 64 networks, sized so one run takes about
# 5 minutes on a 2-core machine.
#   python -m pref_torchrl preset=pendulum_online method=pebble_disagreement seed=0
defaults:
  - override /env: pendulum
  - _self_
total_frames: 15000
feedback:
  budget: 100
  query_every: 1000
  queries_per_session: 10
eval:
  every: 1000
agent:
  hidden: [64, 64]
