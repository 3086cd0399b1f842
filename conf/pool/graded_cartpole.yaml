# the suite's CartPole pool: graded skill (pref_torchrl.pools.graded), the balancing controller
# degraded by gaussian noise, random actions, stopping (then pushing one way) or lagging, each over
# levels 0..1; every segment records its episode, so the held-out set is whole episodes
defaults:
  - cartpole
  - _self_
label: graded_cartpole
behaviour: graded
episodes: 64
