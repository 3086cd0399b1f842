# PEBBLE/B-Pref parity: K=3, oversampling x10, direct labels only
name: pebble_disagreement
num_members: 3
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
