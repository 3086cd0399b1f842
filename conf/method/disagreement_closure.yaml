# disagreement_closure (a suite lead): PEBBLE disagreement plus the graph. The same 10 pairs per
# round with the largest member disagreement, drawn only among the candidates' pairs the graph has no
# answer for yet (neither ordered by the closure nor tied; none twice in a round), and the reward model
# trained on the closure's labels as well as the answers (include_transitive)
name: disagreement_closure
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
defender: null
