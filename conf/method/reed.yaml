# REED (Metcalf et al., CoRL 2023; apple/ml-reed, train_REED.yaml): every member a REED network
# (state and action encoders, the benchmark's 3 x 64 trunk, a tanh reward head) whose encoder is
# trained on the self-future consistency of the transitions of every training candidate (never a
# held-out episode; online, the replay buffer's segments) for one epoch before each update, then
# with the preferences; PEBBLE disagreement's queries, as REED's experiments with disagreement.
# Departure: Adam instead of REED's SGD (both at 3e-4). REED's epoch is one pass over a replay
# buffer of up to 1e6 transitions, thousands of steps; a pool's epoch is 50-80 steps, after which
# SGD has moved the members' consistency (cosine) from -0.03 to 0.11 on the suite's CartPole pool
# (0.48 after 5 epochs), Adam to 0.90 (0.99 after 5): the encoder REED describes is Adam's.
name: reed
num_members: 5
beta: 3.0
epsilon: 0.0
reset_every: 0
gamma: 1.0
queries_per_round: 10
oversample: 10
include_transitive: false
acquisition:
  _target_: pref_torchrl.acquisition.PairAcquisition
  mode: disagreement
  num_queries: ${..queries_per_round}
  oversample: ${..oversample}
defender: null
representation:
  _target_: pref_torchrl.reward.SelfFutureConsistency
  epochs_per_update: 1.0
  max_steps_per_update: null
  batch_size: 128
  lr: 0.0003
  optimizer: adam   # REED: sgd (see above)
