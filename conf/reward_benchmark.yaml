# The reward-learning benchmark (no RL): python launch/reward_benchmark.py [-m] method=...,... seed=...
defaults:
  - method: hybrid
  - teacher: oracle
  - pool: cartpole
  - graph: hard        # how answers become labels: hard | soft | depth2 | ratings | reask (conf/graph/)
  - _self_

seed: 0
save_model: false          # also write model.pt (ensemble + preference graph) for the report figures
skip_done: true            # a job whose directory already holds summary.json returns at once (resume a sweep)
budget: 100                 # teacher queries
update_every: 10            # queries between ensemble updates (= evaluations)
num_candidates: 50          # M
eval_size: 100              # held-out, stratified by true return
eval_bins: 10
min_labels_for_auto: 10
calibration: none
reward_model:
  lr: 3.0e-4
  batch_size: 512
  max_steps: 50              # per update; PEBBLE-style pair sets with tied returns never reach 97% and would train to the cap
  target_accuracy: 0.97

hydra:
  callbacks:
    job_status:   # job_status.json per job, <sweep dir>/jobs.jsonl per sweep: failed jobs are listed
      _target_: pref_torchrl.hydra_callbacks.JobStatusCallback
  job:
    chdir: true
    config:
      override_dirname:
        exclude_keys: [pool, teacher, method, seed, save_model, skip_done, pool.cache_dir]
  sweep:
    dir: multirun/reward_benchmark/${now:%Y-%m-%d_%H-%M-%S}
    # one directory per (pool, teacher, method, other overrides, seed): sweeps sharing a dir share
    # their runs, and a hyperparameter sweep (method.num_members=3,5,7) gets one dir per value
    subdir: ${pool.label}/${teacher.preset}/${method.name}/${hydra.job.override_dirname}/seed${seed}

