# disagreement_diverse (a suite lead: diversity across a session's queries): PEBBLE
# disagreement plus the graph (disagreement_closure) whose 10 pairs of a round share no segment:
# the pairs of largest member disagreement taken greedily, skipping one that reuses a segment
name: disagreement_diverse
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.PairAcquisition
  mode: disagreement
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
  skip_compared: true
  distinct_segments: true
defender: null
