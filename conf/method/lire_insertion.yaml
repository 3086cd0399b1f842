# lire_insertion: LiRE as published: binary insertion of uniformly random candidates, every search
# step asked (no pseudo-labels; beta and epsilon unused)
name: lire_insertion
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.RankedInsertion
  confidence_filter: null
  candidate_rule: random
  epsilon: 0.0
defender: null
