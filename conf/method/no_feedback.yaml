# The online lower bound: no feedback at all. The same agent, schedule, seeds and
# evaluation; after the entropy warm-up SAC trains on a frozen, untrained reward ensemble (its seeded
# random initialisation, K = 5 members of 3 x 64, the mean over members), and no query is asked.
# What a policy reaches with the warm-up's exploration and a reward that carries no task information.
# Not a reward-benchmark method: pref-torchrl-benchmark refuses it.
name: no_feedback
agent_reward: untrained   # what SAC trains on after the warm-up: learned | env | untrained
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 1
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.PairAcquisition
  mode: uniform
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
