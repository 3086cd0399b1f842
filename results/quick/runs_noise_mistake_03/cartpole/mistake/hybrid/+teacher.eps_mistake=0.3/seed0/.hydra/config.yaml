method:
  name: hybrid
  num_members: 5
  beta: 3.0
  epsilon: 0.1
  reset_every: 50
  gamma: 1.0
  queries_per_round: 1
  oversample: 10
teacher:
  preset: mistake
  eps_mistake: 0.3
pool:
  label: cartpole
  name: cartpole
  path: null
  task: null
  episodes: 60
  random_episodes: 0
  horizon: 200
  segment_length: 50
  stride: 10
  max_per_bin: 40
  cache_dir: ${oc.env:HOME}/.cache/pref_torchrl/pools
graph:
  transitive_weight: 1.0
  max_depth: null
  propagation: closure
  rating_prior: 1.0
  reask_contradictions: false
seed: 0
save_model: false
skip_done: true
budget: 100
update_every: 10
num_candidates: 50
eval_size: 100
eval_bins: 10
min_labels_for_auto: 10
calibration: none
reward_model:
  lr: 0.0003
  batch_size: 512
  max_steps: 50
  target_accuracy: 0.97
