# bald_pairs (a suite lead): PEBBLE's free pairs (10 per round from 100 drawn), ranked by BALD, the
# mutual information between the answer and the reward under the ensemble's members,
# H(mean_k P_k) - mean_k H(P_k), instead of PEBBLE's std of P_k; direct labels only, as PEBBLE
name: bald_pairs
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
  mode: bald
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
