# insertion_disagreement (a suite lead): ranked_insertion whose search step compares the target
# with the group of its open span the ensemble's members disagree most about (the std over members of
# P_k = sigmoid(R_k(target) - R_k(group)), PEBBLE's score), not the span's weighted median; the next
# candidate is, as in ranked_insertion, the one whose rank the members disagree most about
name: insertion_disagreement
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.RankedInsertion
  confidence_filter:
    _target_: pref_torchrl.acquisition.UCBLCBFilter
    beta: ${...beta}
  candidate_rule: disagreement
  epsilon: ${..epsilon}
  pivot: disagreement
  max_queries_per_target: 3
defender: null
