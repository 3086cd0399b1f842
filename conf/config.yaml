# pref_torchrl: one PbRL training job (python -m pref_torchrl). Every setting and its default is a
# field of pref_torchrl.config.schema.TrainConfig (its docstring says what each does); `pref-torchrl --cfg job`
# prints them all. Every key is checked at start-up.
defaults:
  - train_schema       # the settings and their defaults (Hydra's ConfigStore, from pref_torchrl.config.schema)
  - env: cartpole
  - method: hybrid
  - teacher: oracle
  - agent: sac
  - graph: hard        # how answers become labels: hard | soft | depth2 | ratings | reask (conf/graph/)
  - _self_
  - preset: null        # an anchor's settings by name, over this file: conf/preset/ (e.g. preset=pebble_button_press_10k)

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
