method:
  name: lire_insertion
  num_members: 5
  beta: 3.0
  epsilon: 0.0
  reset_every: 0
  gamma: 1.0
  queries_per_round: 1
  oversample: 10
teacher:
  preset: oracle
  ties: equal
pool:
  label: door_open
  name: metaworld
  path: null
  task: door-open-v3
  episodes: 60
  random_episodes: 4
  horizon: 150
  segment_length: 50
  stride: 5
  max_per_bin: 60
  cache_dir: ${oc.env:HOME}/.cache/pref_torchrl/pools
graph:
  transitive_weight: 1.0
  max_depth: null
  propagation: closure
  rating_prior: 1.0
  reask_contradictions: false
  equal_closure: true
seed: 5
save_model: false
skip_done: true
budget: 100
update_every: 10
update_at:
- 2
- 4
- 6
- 8
- 10
- 12
- 14
- 16
- 18
- 20
- 25
- 30
- 35
- 40
- 45
- 50
- 60
- 70
- 80
- 90
- 100
num_candidates: 50
eval_size: 100
eval_bins: 10
min_labels_for_auto: 10
calibration: none
reward_model:
  lr: 0.001
  batch_size: 512
  max_steps: 100
  target_accuracy: null
  num_cells:
  - 64
  - 64
  - 64
