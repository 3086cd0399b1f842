# The reward-learning benchmark (no RL): pref-torchrl-benchmark [-m] method=...,... seed=...
# Every setting and its default is a field of pref_torchrl.config.schema.BenchmarkConfig (its docstring
# says what each does, and why the reward model is 3 x 64 trained 100 steps per update);
# `pref-torchrl-benchmark --cfg job` prints them all.
defaults:
  - benchmark_schema   # the settings and their defaults (Hydra's ConfigStore, from pref_torchrl.config.schema)
  - method: hybrid
  - teacher: oracle
  - pool: cartpole
  - graph: hard        # how answers become labels: hard | soft | depth2 | ratings | reask (conf/graph/)
  - _self_

hydra:
  help:   # pref-torchrl-benchmark --help: the groups this job composes, not every group of conf/ (env, agent and preset
          # are the training job's, which the benchmark refuses)
    app_name: pref-torchrl-benchmark
    header: |
      ${hydra.help.app_name}: one reward-learning benchmark job (one method, one seed, one segment pool; no RL).
    template: |
      ${hydra.help.header}
      == Configuration groups ==
      Compose your configuration from those groups (group=option)

      ${pref_torchrl_config_groups:graph,method,pool,teacher}

      == Config ==
      Override anything in the config (foo.bar=value)

      $CONFIG

      ${hydra.help.footer}
  callbacks:
    job_status:   # job_status.json per job, <sweep dir>/jobs.jsonl per sweep: failed jobs are listed
      _target_: pref_torchrl.hydra_callbacks.JobStatusCallback
  job:
    name: reward_benchmark   # the job's log file, whichever entry point started it
    chdir: true
    config:
      override_dirname:
        exclude_keys: [pool, teacher, method, seed, save_model, skip_done, pool.cache_dir, pool.path, pool.label, eval_split]
  sweep:
    dir: multirun/reward_benchmark/${now:%Y-%m-%d_%H-%M-%S}
    # one directory per (pool, teacher, method, other overrides, seed): sweeps sharing a dir share
    # their runs, and a hyperparameter sweep (method.num_members=3,5,7) gets one dir per value
    subdir: ${pool.label}/${teacher.preset}/${method.name}/${hydra.job.override_dirname}/seed${seed}
