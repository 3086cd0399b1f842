# The spread UCB/LCB pseudo-labels (spread_pseudo_labels.yaml) with SURF's in-step pseudo-labels and crops
name: spread_surf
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
semi_supervised:
  _target_: pref_torchrl.reward.ConfidentPairLabels
  threshold: 0.95
  ratio: 1
  weight: 1.0
augmentation:
  _target_: pref_torchrl.reward.TemporalCrop
  window: 5
  crop_range: 5
