# The online upper bound: the same agent, schedule, seeds and evaluation, but after the
# entropy warm-up SAC trains on the env's own reward, ("next", "reward"); no query is asked. The
# ensemble and acquisition below are never trained or used (the held-out rho column stays that of
# an untrained model). Not a reward-benchmark method: pref-torchrl-benchmark refuses it.
name: true_reward
agent_reward: env   # what SAC trains on after the warm-up: learned | env | untrained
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
