# @package _global_
# MetaWorld drawer-close SAC from preferences, the MetaWorld task of the online tables, sized
# for a 2-core machine: 12,000 frames (80 episodes of 150 steps; 1,000 random, 2,000 entropy warm-up),
# 2 x 256 SAC networks with an initial entropy temperature of 0.1, 500 queries in sessions of 50 (one every
# 1,000 frames from the end of the warm-up), an evaluation of 5 episodes every 2,000 frames; the reward
# model of the fair protocol.
# How it was chosen (results/online/README.md): first reach_online's settings on drawer-close (500-step episodes,
# alpha 1.0): the true reward scored 0.53, 0.13 and 0.00 on seeds 0-2 (the mean success of the last three
# evaluations; SAC did not hold the task; runs kept in results/online/probes/drawer_close_ep500).
# A probe with 150-step episodes (80 episodes in the same frames instead of 24) and alpha_init 0.1 (PEBBLE's
# MetaWorld SAC), the settings below, scored 0.93 and 0.87 on seeds 0-1; which change matters is not measured.
#   python -m pref_torchrl preset=drawer_close_online method=pebble_disagreement seed=0
defaults:
  - override /env: drawer_close
  - _self_
env:
  max_episode_steps: 150
total_frames: 12000
feedback:
  budget: 500
  query_every: 1000
  queries_per_session: 50
eval:
  every: 2000
agent:
  hidden: [256, 256]
  alpha_init: 0.1
