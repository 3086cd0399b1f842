# proximity (see pref_torchrl.trainers.methods.make_method)
name: proximity
num_members: 5
beta: 3.0
epsilon: 0.1
reset_every: 50
gamma: 1.0
queries_per_round: 1
oversample: 10
