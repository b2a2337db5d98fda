# Followers trained along the paper's trajectory T8 from T0 = 1.5: the same config as the preset
# `traj_T8_t1.5` (`ctma presets --write DIR` writes every preset as a file like this one).
#
#   ctma train examples/traj_T8.yaml --out runs/traj_T8
#
# tests/test_examples.py checks that this file validates and equals the preset.
name: traj_T8_t1.5
episodes: 3000
steps: 500
checkpoint_every: 500
env:
  rules: paper
culture:                  # the follower culture: -1 per laser shot, +5 per step inside the target zone
  id: pacifist_follower
  params: {laser_penalty: -1.0, target_reward: 5.0}
zones:                    # the zone moves along T8 with the training durations (100 steps per waypoint)
  kind: trajectory
  name: T8
  mode: train
learn:
  t0: 1.5
  lr: 0.001
  gamma: 0.99
  max_grad_norm: 8000.0
  norm: instance
eval_temperature: checkpoint
evaluation:
  kind: followers         # the paper's follower protocol (every trajectory)
