# Local parallel sweep: hydra-joblib-launcher, one job per worker process (loky).
#   pref-torchrl-benchmark -m hydra/launcher=local hydra.launcher.n_jobs=2 'seed=range(4)'
# joblib caps each worker's BLAS/OpenMP threads at cores / n_jobs, so jobs do not oversubscribe.
defaults:
  - joblib
  - _self_

n_jobs: 2          # parallel jobs; -1 = one per core
