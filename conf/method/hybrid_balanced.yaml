# hybrid_balanced (a suite lead): the thesis's hybrid (hybrid.yaml) trained on balanced batches:
# the teacher's answers hold half of the loss's weight and its pseudo-labels and closure labels the
# other half however many they are (SourceWeights human_share 0.5), with SURF's down-weighting of
# pseudo-labels (auto 0.5, against the closure's labels)
name: hybrid_balanced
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
    rule: thesis
  selector:
    _target_: pref_torchrl.acquisition.ActiveDethroning
    rule: thesis
  epsilon: ${..epsilon}
defender:
  _target_: pref_torchrl.graph.RootPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
label_weights:
  _target_: pref_torchrl.graph.SourceWeights
  auto: 0.5
  human_share: 0.5
