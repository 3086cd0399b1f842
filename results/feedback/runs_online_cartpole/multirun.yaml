hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: /work/main/results/feedback/runs_online_cartpole
    subdir: ${method.name}/seed${seed}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    job_status:
      _target_: pref_torchrl.hydra_callbacks.JobStatusCallback
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.sweep.dir=/work/main/results/feedback/runs_online_cartpole
    - hydra.sweep.subdir=${method.name}/seed${seed}
    - hydra.mode=MULTIRUN
    task:
    - method=pebble_uniform,hybrid
    - seed=0,1,2,3,4
    - env=cartpole
    - teacher=oracle
    - progress=false
    - resume=true
    - preset=cartpole_online
  job:
    name: cli
    chdir: true
    override_dirname: env=cartpole,method=pebble_uniform,hybrid,preset=cartpole_online,progress=false,resume=true,seed=0,1,2,3,4,teacher=oracle
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      preset: cartpole_online
      graph: hard
      agent: sac
      teacher: oracle
      method: hybrid
      env: cartpole
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
env:
  name: cartpole
  horizon: 200
  continuous: false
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
