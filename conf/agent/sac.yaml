# SAC (DiscreteSACLoss for discrete actions), sota-implementations defaults
hidden: [256, 256]
lr: 3.0e-4
gamma: 0.99
tau: 0.005
alpha_init: 1.0
target_entropy_weight: 0.2
batch_size: 256
utd_ratio: 1.0
