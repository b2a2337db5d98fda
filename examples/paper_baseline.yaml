# The paper's temperature baseline at T0 = 1.0 with 300-step episodes: the same config as the preset
# `baseline_t1.0_300` (`ctma presets --write DIR` writes every preset as a file like this one).
#
#   ctma train examples/paper_baseline.yaml --out runs/paper_baseline
#
# tests/test_examples.py checks that this file validates and equals the preset.
name: baseline_t1.0_300
episodes: 3000
steps: 300
checkpoint_every: 500
env:
  rules: paper            # the original's quirks (see docs/crossing.md); `clean` fixes them
culture:                  # team reward shaping by registry id: -1 per laser shot
  id: pacifist
  params: {laser_penalty: -1.0}
zones:                    # no target zone: the team is on its own
  kind: none
learn:                    # REINFORCE as the paper ran it
  t0: 1.0
  lr: 0.001
  gamma: 0.99
  max_grad_norm: 8000.0
  norm: instance
eval_temperature: checkpoint
evaluation:
  kind: baseline          # the paper's baseline protocol (no zone)
