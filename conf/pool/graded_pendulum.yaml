# the suite's Pendulum-v1 pool: the energy swing-up + PD expert (pref_torchrl.envs.pendulum)
# degraded by gaussian noise, random torques, stopping (zero torque) or lagging, each over levels 0..1
defaults:
  - cartpole
  - _self_
label: graded_pendulum
name: pendulum
behaviour: graded
episodes: 64
