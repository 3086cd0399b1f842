# The thesis's UCB/LCB pseudo-labels without the star: PEBBLE disagreement's queries (BALD ties
# it on the suite, so the reference isolates the labels), and each round up to 200 random pairs
# of the round's candidates decided by the UCB/LCB filter (beta 3), at most 3 pseudo-labels per
# segment over the run, each weighted 0.5; no closure (direct labels only)
name: spread_pseudo_labels
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.SpreadPseudoLabels
  base:
    _target_: pref_torchrl.acquisition.PairAcquisition
    mode: disagreement
    num_queries: ${...queries_per_round}
    oversample: ${...oversample}
  confidence_filter:
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
    rule: thesis
  pairs_per_round: 200
  max_per_segment: 3
defender: null
label_weights:
  _target_: pref_torchrl.graph.SourceWeights
  auto: 0.5
