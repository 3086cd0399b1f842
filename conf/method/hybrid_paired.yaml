# hybrid_paired: the hybrid with the paired rule for both parts: UCB/LCB and P(win) from the members'
# paired differences d_k = R_k(challenger) - R_k(defender) (member offsets cancel)
name: hybrid_paired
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
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
    rule: paired
  selector:
    _target_: pref_torchrl.acquisition.ActiveDethroning
    rule: paired
  epsilon: ${..epsilon}
defender:
  _target_: pref_torchrl.graph.RootPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
