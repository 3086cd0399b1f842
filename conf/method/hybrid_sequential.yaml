# hybrid_sequential: the thesis's hybrid (hybrid.yaml) with SeqRank's sequential defender
# instead of the root: each challenger becomes the next defender, so the teacher also compares two
# ordinary segments, not only the best one against the rest. Why: online on drawer-close the hybrid's
# reward ranked the segments that do not succeed against each other backwards (results/online/README.md), which
# root-pairwise answers cannot correct: they compare every challenger with the current best.
# The reset every 50 comparisons still draws the defender from the PageRank top 3.
name: hybrid_sequential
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
  _target_: pref_torchrl.graph.SequentialPairwise
  reset_every: ${..reset_every}
  reset_top_k: 3
