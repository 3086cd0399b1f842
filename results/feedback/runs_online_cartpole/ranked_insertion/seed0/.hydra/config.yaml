env:
  name: cartpole
  horizon: 200
  continuous: false
method:
  name: ranked_insertion
  num_members: 5
  beta: 3.0
  epsilon: 0.1
  reset_every: 0
  gamma: 1.0
  queries_per_round: 1
  oversample: 10
teacher:
  preset: oracle
  ties: equal
agent:
  hidden:
  - 64
  - 64
  lr: 0.0003
  gamma: 0.99
  tau: 0.005
  alpha_init: 1.0
  target_entropy_weight: 0.2
  batch_size: 256
  utd_ratio: 1.0
graph:
  transitive_weight: 1.0
  max_depth: null
  propagation: closure
  rating_prior: 1.0
  reask_contradictions: false
  equal_closure: true
seed: 0
device: auto
run_dir: .
resume: true
progress: false
logger: csv
total_frames: 15000
frames_per_batch: null
num_envs: 1
random_steps: 1000
warmup_steps: 2000
buffer_size: 100000
relabel: eager
checkpoint_every_queries: 10
stop_after_checkpoint: null
reward_model:
  lr: 0.001
  batch_size: 512
  max_steps: 100
  target_accuracy: null
  num_cells:
  - 64
  - 64
  - 64
feedback:
  budget: 100
  query_every: 1000
  queries_per_session: 10
  segment_length: 50
  num_candidates: 50
  min_labels_for_auto: 10
  calibration: none
entropy:
  k: 5
  reference_size: 10000
eval:
  every: 1000
  heldout_segments: 200
