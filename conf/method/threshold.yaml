# threshold: margin pseudo-labels |mu(def) - mu(chal)| > gamma (ADPO/SURF style, the foil of UCB/LCB),
# a random challenger, no epsilon bypass (beta and epsilon unused)
name: threshold
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 50
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.DefenderChallengerAcquisition
  confidence_filter:
    _target_: pref_torchrl.acquisition.ThresholdFilter
    gamma: ${...gamma}
  selector:
    _target_: pref_torchrl.acquisition.RandomChallenger
  epsilon: 0.0
defender:
  _target_: pref_torchrl.graph.RootPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
