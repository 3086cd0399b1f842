# thesis defaults: K=5, beta=3, root defender, epsilon 0.1, defender reset every 50 comparisons
name: hybrid
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 50
gamma: 1.0
queries_per_round: 1
oversample: 10
