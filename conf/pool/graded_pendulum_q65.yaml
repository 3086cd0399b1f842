# the suite's Pendulum-v1 pool: the energy swing-up + PD expert (pref_torchrl.envs.pendulum)
# degraded by gaussian noise, random torques, stopping (zero torque) or lagging, each over levels 0..1;
# 256 episodes, each from its own random start
# this variant keeps the segments whose true return is above the pool's 0.65 quantile: the whole pool
# and its upper half fail the screen (PEBBLE uniform ranks them at 0.93 and 0.90 after 10 queries);
# the top quarter (64 episodes) is ranked by an untrained ensemble (|rho| 0.73)
defaults:
  - graded_pendulum
  - _self_
label: graded_pendulum_q65
episodes: 256
min_return_quantile: 0.65   # the best 35% of the behaviour (keep_upper_returns), then balanced
