# The two best model sides of the lead screen together: REED's encoder (reed.yaml) under the
# spread UCB/LCB pseudo-labels (spread_pseudo_labels.yaml), PEBBLE disagreement's queries
name: reed_spread
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.SpreadPseudoLabels
  base:
    _target_: pref_torchrl.acquisition.PairAcquisition
    mode: disagreement
    num_queries: ${...queries_per_round}
    oversample: ${...oversample}
  confidence_filter:
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
    rule: thesis
  pairs_per_round: 200
  max_per_segment: 3
defender: null
label_weights:
  _target_: pref_torchrl.graph.SourceWeights
  auto: 0.5
representation:
  _target_: pref_torchrl.reward.SelfFutureConsistency
  epochs_per_update: 1.0
  max_steps_per_update: null
  batch_size: 128
  lr: 0.0003
  optimizer: adam   # REED: sgd (see reed.yaml)
