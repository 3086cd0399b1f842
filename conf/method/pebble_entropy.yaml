# PEBBLE (B-Pref feed_type 0/1/2): free pairs, oversampling x10, direct labels only. K=5 like every
# method (the fair protocol: the same reward model for all); B-Pref's K=3 is in conf/preset/pebble_*
name: pebble_entropy
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.PairAcquisition
  mode: entropy
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
