# the suite's MetaWorld drawer-open-v3 pool: the scripted expert (metaworld.policies) degraded by
# gaussian noise, random actions, stopping (zero action) or lagging, each over levels 0..1
# (pref_torchrl.pools.graded); each episode a fresh goal variation, none fully random
# this variant keeps the segments whose true return is in the pool's top quarter: the whole pool and
# its upper half fail the screen (PEBBLE uniform ranks them after 10 queries: 0.867, 0.864)
defaults:
  - graded_drawer_open
  - _self_
label: graded_drawer_open_q75
min_return_quantile: 0.75   # the best quarter of the behaviour (keep_upper_returns), then balanced
