# closure_gain: ask the pair the closure does not order that maximises P(1-P) x the closure labels its
# answer is expected to add (P: the thesis's win probability); no pseudo-labels (beta, epsilon unused):
# with UCB/LCB ones the pairs of largest gain it labelled itself joined big components wrongly
# (results/feedback/README.md)
name: closure_gain
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
include_transitive: true
acquisition:
  _target_: pref_torchrl.acquisition.ClosureGainPairs
  confidence_filter: null
defender: null
