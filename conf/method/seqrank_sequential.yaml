# seqrank_sequential (see pref_torchrl.trainers.methods.make_method)
name: seqrank_sequential
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 1
oversample: 10
