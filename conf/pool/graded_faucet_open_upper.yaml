# the suite's MetaWorld faucet-open-v3 pool: the scripted expert (metaworld.policies) degraded by
# gaussian noise, random actions, stopping (zero action) or lagging, each over levels 0..1
# (pref_torchrl.pools.graded); each episode a fresh goal variation, none fully random
# this variant keeps the segments whose true return is in the pool's upper half
defaults:
  - cartpole
  - _self_
label: graded_faucet_open_upper
name: metaworld
task: faucet-open-v3
behaviour: graded
episodes: 64
horizon: 150
min_return_quantile: 0.5   # the better half of the behaviour (keep_upper_returns), then balanced
