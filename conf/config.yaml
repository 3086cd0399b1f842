# pref_torchrl: one PbRL training job (python -m pref_torchrl). Every key is checked at start-up.
defaults:
  - env: cartpole
  - method: hybrid
  - teacher: oracle
  - agent: sac
  - graph: hard        # how answers become labels: hard | soft | depth2 | ratings | reask (conf/graph/)
  - _self_
  - preset: null        # an anchor's settings by name, over this file: conf/preset/ (e.g. preset=pebble_button_press_10k)

seed: 0
device: auto            # auto | cpu | cuda[:N]
run_dir: .              # Hydra chdirs into outputs/<date>/<time> (or multirun/...), so "." is the job dir
resume: false           # continue from <run_dir>/checkpoint.pt
progress: true          # tqdm bar on stderr, drawn only when stderr is a terminal (none in log files)
logger: csv             # csv | tensorboard | wandb | mlflow | "" (none)

total_frames: 15000
frames_per_batch: null  # null: one episode per env per batch; else a multiple of num_envs x episode length
num_envs: 1             # training envs stepped in parallel worker processes (torchrl ParallelEnv)
random_steps: 1000      # PEBBLE: random actions first
warmup_steps: 2000      # then SAC on the kNN state entropy (PEBBLE 9000; thesis 2000 for CartPole)
buffer_size: 100000
relabel: eager          # eager: rewrite the whole buffer after each ensemble update (PEBBLE); sample: at sample time
checkpoint_every_queries: 10
stop_after_checkpoint: null   # testing aid: stop after the N-th query session's checkpoint

reward_model:
  lr: 3.0e-4
  # pairs per member per step. Each step forwards every *unique* segment once, and a closure
  # reuses a few hundred segments in thousands of pairs, so 512 pairs cost about what 128 do
  # (the default run measured 25 s -> a few s per query session); PEBBLE uses 128.
  batch_size: 512
  max_steps: 300
  target_accuracy: 0.97    # PEBBLE's early stop; null trains exactly max_steps steps per update
  num_cells: [256, 256, 256]   # each member's hidden widths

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
  help:   # pref-torchrl --help: the app's name and what it does, over Hydra's default groups and config listing
    app_name: pref-torchrl
    header: |
      ${hydra.help.app_name}: train a SAC agent on a reward learned from preference queries (PbRL, PEBBLE-style).
      Main groups: method=<how queries are chosen> teacher=<who answers> env=<task> preset=<named settings>.
  callbacks:
    job_status:   # job_status.json per job, <sweep dir>/jobs.jsonl per sweep: failed jobs are listed
      _target_: pref_torchrl.hydra_callbacks.JobStatusCallback
  job:
    chdir: true
