# The revised design of the strategist's held-out test (PROTOCOL.md, "Revision 2"), committed before any of its
# runs. What changed from design.yaml, and on what it was chosen: the master policy is fitted to the cells' scores
# by the expected-score objective (the share the test measures) on every named variant and 120 drawn ones, chosen
# by design_study.py's cross-validation over the training family alone (design_study.json); design.yaml's held-out
# families are spent (their results were read), so this design draws five new ones from seeds used nowhere else.
candidates:
  # As design.yaml: default_candidates(), the feedback leader's parameters learned by CEM on food_d37 with
  # zone-seeking followers.
  feedback_cem: {generations: 8, population: 16, episodes_per_candidate: 2, final_episodes: 16, seed: 0, steps: 600}
training:
  named: true          # every named variant (food_d37 among them)
  drawn: 120           # and 120 drawn from the variant generator with seed 1 (design.yaml's 16 are the first 16)
  drawn_seed: 1
master_policy:
  targets: score       # the cells' scores: agents crossed, the objective's first criterion
  config: {objective: expected_score}
evaluation:            # as design.yaml: every (variant, pair) cell 8 episodes of 600 steps; the rehearsal its own 8
  episodes: 8
  steps: 600
  score: {lexicographic: [{metric: crossed}, {metric: apples_per_agent}]}
seed: 0                # root seed of the training table's episodes
held_out:
  draw: 12
  seeds: [6201, 6202, 6203, 6204, 6205]
goal: 0.95             # issue 28: >= 95 % of the best per-variant choice, for the rehearsal and the master policy
