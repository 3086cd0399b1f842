# REED's encoder (reed.yaml) under SURF's pseudo-labels and crops (surf.yaml), disagreement's queries
name: reed_surf
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.PairAcquisition
  mode: disagreement
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
representation:
  _target_: pref_torchrl.reward.SelfFutureConsistency
  epochs_per_update: 1.0
  max_steps_per_update: null
  batch_size: 128
  lr: 0.0003
  optimizer: adam   # REED: sgd (see reed.yaml)
semi_supervised:
  _target_: pref_torchrl.reward.ConfidentPairLabels
  threshold: 0.95
  ratio: 1
  weight: 1.0
augmentation:
  _target_: pref_torchrl.reward.TemporalCrop
  window: 5
  crop_range: 5
