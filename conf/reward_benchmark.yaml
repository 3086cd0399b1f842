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
update_every: 10            # queries between ensemble updates (= evaluations), unless update_at is set
# the query counts to update and evaluate at: every 2 queries up to 20 (the early curve decides
# "queries to rho 0.9"), every 5 up to 50, every 10 after; a round never runs past the next one
update_at: [2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 25, 30, 35, 40, 45, 50, 60, 70, 80, 90, 100]
num_candidates: 50          # M
eval_size: 100              # held-out, stratified by true return
eval_bins: 10
min_labels_for_auto: 10
calibration: none
# the same reward model, trained the same way, for every method (the fair protocol): each update
# takes exactly max_steps gradient steps on batches of at most batch_size labels, warm-started
# from the last update, whatever the label mix (PEBBLE's stop at 97% train accuracy fired after
# 1-3 steps once pseudo- and closure labels dominated). num_cells: 3 x 64 instead of the thesis's
# 3 x 256 to fit this 2-core machine (15x cheaper per step; benchmarks/bench_reward_update.py),
# with the same ceiling where measured (docs/feedback_efficiency.md)
reward_model:
  lr: 1.0e-3
  batch_size: 512
  max_steps: 100             # gradient steps per update, every method alike
  target_accuracy: null      # PEBBLE's early stop (0.97) for parity runs only
  num_cells: [64, 64, 64]

hydra:
  callbacks:
    job_status:   # job_status.json per job, <sweep dir>/jobs.jsonl per sweep: failed jobs are listed
      _target_: pref_torchrl.hydra_callbacks.JobStatusCallback
  job:
    name: reward_benchmark   # the job's log file, whichever entry point started it
    chdir: true
    config:
      override_dirname:
        exclude_keys: [pool, teacher, method, seed, save_model, skip_done, pool.cache_dir, pool.path, pool.label]
  sweep:
    dir: multirun/reward_benchmark/${now:%Y-%m-%d_%H-%M-%S}
    # one directory per (pool, teacher, method, other overrides, seed): sweeps sharing a dir share
    # their runs, and a hyperparameter sweep (method.num_members=3,5,7) gets one dir per value
    subdir: ${pool.label}/${teacher.preset}/${method.name}/${hydra.job.override_dirname}/seed${seed}

