# the suite's MetaWorld door-open-v3 pool with misperceived goals alone: the scripted expert acting
# on object and goal positions shifted by up to 0.12 m in a direction drawn per episode (the offset
# kind of pref_torchrl.pools.graded), over levels 0..1; fails the screen (an untrained ensemble ranks
# it at |rho| 0.71, PEBBLE uniform at 0.95 after 10 queries): kept as an "easy" pool
defaults:
  - graded_door_open
  - _self_
label: graded_door_open_offset
kinds: [offset]
