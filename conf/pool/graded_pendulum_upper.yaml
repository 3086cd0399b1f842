# the suite's Pendulum-v1 pool: the energy swing-up + PD expert (pref_torchrl.envs.pendulum)
# degraded by gaussian noise, random torques, stopping (zero torque) or lagging, each over levels 0..1
# this variant keeps the segments whose true return is in the pool's upper half
defaults:
  - cartpole
  - _self_
label: graded_pendulum_upper
name: pendulum
behaviour: graded
episodes: 64
min_return_quantile: 0.5   # the better half of the behaviour (keep_upper_returns), then balanced
