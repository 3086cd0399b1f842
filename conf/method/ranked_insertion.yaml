# ranked_insertion: LiRE's binary insertion into the closure's ranked list of tie groups, with the
# thesis's parts: a search step the UCB/LCB filter (beta) decides becomes a pseudo-label; the next
# candidate is the one whose rank the ensemble's members disagree most about (epsilon of them at
# random); each step compares with the model's weighted median of the open span; at most 3 questions
# per candidate (more segments labelled for the same queries; results/feedback/README.md)
name: ranked_insertion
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
  pivot: model
  max_queries_per_target: 3
defender: null
