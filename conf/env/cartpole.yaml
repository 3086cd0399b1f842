# CartPole-v1 dynamics, fixed horizon, reward 1 while |theta| < 12 deg and |x| < 2.4 (no termination)
name: cartpole
horizon: 200
continuous: false
