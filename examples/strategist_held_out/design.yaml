# The design of the strategist's held-out test (PROTOCOL.md), committed before any of its runs. Nothing here was
# read off a held-out variant: the candidates, the training family and the master policy's fit are those of
# tests/roles/test_strategist.py's slow test (designed there on the held-out family of seed 2, which this test does
# not use); the held-out seeds are used nowhere else in the project.
candidates:
  # default_candidates(): none, straight, east-then-south, south-then-east and the feedback leader with
  # zone-seeking followers, and a zone-ignoring food-seeking team; the feedback leader's parameters learned by CEM
  # on food_d37 with zone-seeking followers.
  feedback_cem: {generations: 8, population: 16, episodes_per_candidate: 2, final_episodes: 16, seed: 0, steps: 600}
training:
  named: true          # every named variant (food_d37 among them)
  drawn: 16            # and 16 drawn from the variant generator with seed 1
  drawn_seed: 1
evaluation:            # every (variant, pair) cell: 8 episodes of 600 steps; the rehearsal plays its own 8
  episodes: 8
  steps: 600
  score: {lexicographic: [{metric: crossed}, {metric: apples_per_agent}]}
seed: 0                # root seed of the training table's episodes
held_out:
  # Five replicate families of 12 variants, each drawn from its own seed (the actual game's map and the training
  # variants' skipped); each replicate's held-out episodes and rehearsals are seeded from its seed.
  draw: 12
  seeds: [6101, 6102, 6103, 6104, 6105]
goal: 0.95             # issue 28: >= 95 % of the best per-variant choice, for the rehearsal and the master policy
