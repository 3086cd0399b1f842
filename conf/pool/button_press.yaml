# MetaWorld button-press-v3 segments from the scripted expert (metaworld.policies) with
# N(0, 0.1) action noise and a random action with probability e/(episodes-1) in episode e,
# plus fully random episodes; each episode a fresh goal variation
defaults:
  - cartpole
  - _self_
label: button_press
name: metaworld
task: button-press-v3
episodes: 60
random_episodes: 4
horizon: 150
stride: 5
max_per_bin: 60
