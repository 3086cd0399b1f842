# the suite's MetaWorld door-open-v3 pool: the scripted expert (metaworld.policies) degraded by
# gaussian noise, random actions, stopping (zero action) or lagging, each over levels 0..1
# (pref_torchrl.pools.graded); 128 episodes, each a fresh goal variation, none fully random
# this variant keeps the segments whose true return is in the pool's top fifth: the whole pool fails the
# screen (an untrained ensemble ranks it at |rho| 0.77, PEBBLE uniform at 0.96 after 10 queries), and
# so do its upper half (0.54, 0.91) and top quarter of 64 episodes (0.32, 0.83)
defaults:
  - graded_door_open
  - _self_
label: graded_door_open_q80
episodes: 128
min_return_quantile: 0.8   # the best fifth of the behaviour (keep_upper_returns), then balanced
