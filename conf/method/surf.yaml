# SURF (Park et al., ICLR 2022; alinlab/SURF, reward_model_semi_dataaug.py and
# config/train_PEBBLE_semi_dataaug.yaml): PEBBLE disagreement's queries, and in every reward step
# each member's confident pseudo-labels of random unlabelled pairs (threshold_u 0.95, mu 1,
# lambda_u 1) and temporal crops of every pair (dataaug_window 5, crop_range 5). SURF's config
# samples uniformly (feed_type 0); disagreement here, so the pairing with PEBBLE disagreement
# measures the model side alone. The unlabelled pairs are drawn anew each step among every
# training candidate (SURF stores 10 random pairs per query from the replay buffer).
name: surf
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
semi_supervised:
  _target_: pref_torchrl.reward.ConfidentPairLabels
  threshold: 0.95
  ratio: 1
  weight: 1.0
augmentation:
  _target_: pref_torchrl.reward.TemporalCrop
  window: 5
  crop_range: 5
