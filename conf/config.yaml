# pref_torchrl: one PbRL training job (python -m pref_torchrl). Every key is checked at start-up.
defaults:
  - env: cartpole
  - method: hybrid
  - teacher: oracle
  - agent: sac
  - _self_

seed: 0
device: auto            # auto | cpu | cuda[:N]
run_dir: .              # Hydra chdirs into outputs/<date>/<time> (or multirun/...), so "." is the job dir
resume: false           # continue from <run_dir>/checkpoint.pt
progress: true
logger: csv             # csv | tensorboard | wandb | mlflow | "" (none)

total_frames: 20000
frames_per_batch: 200   # must divide (or be a multiple of) the episode length
random_steps: 1000      # PEBBLE: random actions first
warmup_steps: 2000      # then SAC on the kNN state entropy (PEBBLE 9000; thesis 2000 for CartPole)
buffer_size: 100000
relabel: eager          # eager: rewrite the whole buffer after each ensemble update (PEBBLE); sample: at sample time
checkpoint_every_queries: 10
stop_after_checkpoint: null   # testing aid: stop after the N-th query session's checkpoint

reward_model:
  lr: 3.0e-4
  batch_size: 128
  max_steps: 300
  target_accuracy: 0.97

feedback:
  budget: 100
  query_every: 1000     # env frames between query sessions
  queries_per_session: 10
  segment_length: 50
  num_candidates: 50    # M
  min_labels_for_auto: 10
  calibration: none     # none | temperature | adaptive_beta

entropy:
  k: 5
  reference_size: 10000

eval:
  every: 2000
  heldout_segments: 200

hydra:
  job:
    chdir: true
