# @package _global_
# MetaWorld drawer-close SAC from preferences (issue 23), the MetaWorld task of the online tables, sized
# for a 2-core machine: 12,000 frames (24 episodes of 500 steps; 1,000 random, 2,000 entropy warm-up),
# 2 x 256 SAC networks, 500 queries in 10 sessions of 50 (one every 1,000 frames from the end of the
# warm-up), an evaluation of 5 episodes every 2,000 frames; the reward model of the fair protocol.
# Chosen by a probe (method=true_reward and no_feedback, seed 0, reach_online's settings on drawer-close,
# side by side): the true reward succeeded on 5 of 5 evaluation episodes at 5,000 frames and 3 of 5 at
# 10,000, the lower bound on 1 of 5 at both; reach's true reward needed 25,000 frames and lost it again.
# Not yet a task that counts: on these settings the true reward's score (mean success of the last three
# evaluations) was 0.53, 0.13 and 0.00 on seeds 0-2 (17 minutes a run, three at a time): SAC does not
# hold the task at this budget (docs/online.md).
#   python -m pref_torchrl preset=drawer_close_online method=pebble_disagreement seed=0
defaults:
  - override /env: drawer_close
  - _self_
total_frames: 12000
feedback:
  budget: 500
  query_every: 1000
  queries_per_session: 50
eval:
  every: 2000
agent:
  hidden: [256, 256]
