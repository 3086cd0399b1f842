# A REFERENCE, NOT A METHOD: it reads the true returns. Among PEBBLE disagreement's own candidate
# pairs (100 random pairs of the round's candidates), it asks those the current ensemble orders
# wrongly, the largest true gap first, then disagreement's best; refused with any teacher but a
# scripted one. What selection that knows the model's errors buys (greedy, not a ceiling).
name: informed_oracle
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.InformedPairs
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
