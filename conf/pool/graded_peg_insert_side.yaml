# the suite's MetaWorld peg-insert-side-v3 pool: the scripted expert (metaworld.policies) degraded by
# gaussian noise, random actions, stopping (zero action) or lagging, each over levels 0..1
# (pref_torchrl.pools.graded); each episode a fresh goal variation, none fully random
defaults:
  - cartpole
  - _self_
label: graded_peg_insert_side
name: metaworld
task: peg-insert-side-v3
behaviour: graded
episodes: 64
horizon: 150
