# no_transitivity: the hybrid trained on direct labels only (human and pseudo-labels, no closure labels)
name: no_transitivity
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 50
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.DefenderChallengerAcquisition
  confidence_filter:
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
    rule: thesis
  selector:
    _target_: pref_torchrl.acquisition.ActiveDethroning
    rule: thesis
  epsilon: ${..epsilon}
defender:
  _target_: pref_torchrl.graph.RootPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
