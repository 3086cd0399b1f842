# @package _global_
# MetaWorld reach SAC from preferences, sized for a 2-core machine: 40,000 frames (80
# episodes of 500 steps; 1,000 random, 2,000 entropy warm-up), 2 x 256 SAC networks, up to 510
# queries in sessions of 30 every 2,000 frames (the budget caps them at 500), an evaluation of 5
# episodes every 5,000 frames; the reward model of the fair protocol (the trainer's defaults).
# A first probe, not yet a task that counts: SAC on the true reward (method=true_reward, seed 0, these
# settings) succeeded on 1 of 5 evaluation episodes at 15,000-20,000 frames, 5 of 5 at 25,000, then
# 4, 3 and 1 of 5 at 30,000, 35,000 and 40,000 (about 25 minutes beside another run): SAC itself is
# unstable here, so the agent is to be tuned with true_reward first (results/online/README.md). With agent.lr=0.0001
# (with or without agent.alpha_init=0.1) it was steadier but reached at most 3 of 5 by 40,000 frames.
#   python -m pref_torchrl preset=reach_online method=pebble_disagreement seed=0
defaults:
  - override /env: reach
  - _self_
total_frames: 40000
feedback:
  budget: 500
  query_every: 2000
  queries_per_session: 30
eval:
  every: 5000
agent:
  hidden: [256, 256]
