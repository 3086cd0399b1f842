# Slurm sweep through hydra-submitit-launcher: one Slurm array task per job.
#   pref-torchrl-benchmark -m hydra/launcher=slurm hydra.launcher.partition=cpu 'seed=range(20)'
#   python -m pref_torchrl -m hydra/launcher=slurm_gpu hydra.launcher.partition=gpu preset=door_open_10k 'seed=range(10)'
# Every key below is a plain override: hydra.launcher.timeout_min=1440 hydra.launcher.mem_gb=32 ...
# A job killed at its time limit is resubmitted up to max_num_timeout times; with resume=true it
# continues from its checkpoint.pt and preferences.jsonl (nothing answered is asked again).
defaults:
  - submitit_slurm
  - _self_

partition: null            # your cluster's partition (sinfo -s); null = the cluster's default
account: null
qos: null
timeout_min: 240           # wall time per job
cpus_per_task: 2
gpus_per_node: 0
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 64      # jobs of the sweep running at once
max_num_timeout: 0         # resubmissions after a timeout (use with resume=true)
setup: []                  # shell lines run before the job, e.g. ["source ~/venvs/pref/bin/activate"]
