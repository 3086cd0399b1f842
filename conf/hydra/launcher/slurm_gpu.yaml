# As slurm.yaml, with one GPU per job (the trainer picks it up with device=auto) and room for a
# 1M-step MetaWorld run: see docs/scale_out.md for measured wall times per device.
defaults:
  - slurm
  - _self_

gpus_per_node: 1
cpus_per_task: 4
mem_gb: 16
timeout_min: 1440
