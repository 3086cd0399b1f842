# ranked_insertion: LiRE's binary insertion into the closure's ranked list of tie groups, with the
# thesis's parts: a search step the UCB/LCB filter (beta) decides becomes a pseudo-label, and the next
# candidate to insert is the one whose rank the ensemble is least sure of (epsilon of them at random)
name: ranked_insertion
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
