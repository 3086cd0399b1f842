# The thesis's hybrid (defaults: K=5, beta=3, root defender, epsilon 0.1, defender reset every 50
# comparisons): UCB/LCB pseudo-labels, then Active Dethroning picks the challenger to ask about.
# The parts are built by hydra.utils.instantiate from their _target_; they read the method's
# hyperparameters above by interpolation (method.beta=2 changes the filter's beta). A constructor
# argument named `seed` gets the run's seed when the method is built.
name: hybrid
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 50
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.DefenderChallengerAcquisition
  confidence_filter:
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
    rule: thesis
  selector:
    _target_: pref_torchrl.acquisition.ActiveDethroning
    rule: thesis
  epsilon: ${..epsilon}
defender:
  _target_: pref_torchrl.graph.RootPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
