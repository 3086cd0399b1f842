# SeqRank (sequential pairwise defender): a random challenger, no pseudo-labels, no epsilon bypass, no
# defender resets (beta, epsilon and reset_every unused)
name: seqrank_sequential
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.DefenderChallengerAcquisition
  confidence_filter: null
  selector:
    _target_: pref_torchrl.acquisition.RandomChallenger
  epsilon: 0.0
defender:
  _target_: pref_torchrl.graph.SequentialPairwise
  reset_every: 0
