# closure_gain: ask the pair the closure does not order that maximises P(1-P) x the closure labels
# its answer is expected to add; up to 10 UCB/LCB-decided pairs (beta) per round become pseudo-labels
name: closure_gain
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
