# epig_pairs (a suite lead): PEBBLE's free pairs ranked by EPIG, the information an answer is
# expected to give about the answers to 200 random pairs of the round's candidates (the pool's
# unlabelled segments) under the members' joint predictive; a round's 10 pairs share no segment
# (diversity across a session's queries); direct labels only, as PEBBLE
name: epig_pairs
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
  mode: epig
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
  num_targets: 200
  distinct_segments: true
defender: null
