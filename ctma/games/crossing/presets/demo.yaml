# The `ctma demo` pipeline: every CTMA step on the paper's Crossing at a small budget (its steps' times on 2 CPU
# cores are in docs/results/demo/summary.json). Scale the episode counts up for real results (docs/results.md).
#
# How each setting was chosen: budgets (episodes, generations, variants) by the time the demo may take on 2
# cores, never by its evaluation episodes; the score is the paper's own measure, stated once below. No number
# here was read off the 30 evaluation episodes of step 5.
name: demo
seed: 0
game: {map: food_d37, rules: paper}
scout:
  id: drone
  # Follower sims keep the food the drone saw, and one 3-waypoint trajectory toward the goal (like T8).
  params: {sims: {follower_food: seen, trajectory_waypoints: [3]}}
followers:
  - id: reinforce
    name: zone_follower
    # lr 3e-3 instead of the paper's 1e-3: with a budget this small the faster rate learns to follow sooner.
    params: {episodes: 250, t0: 1.5, lr: 0.003, sim_kinds: [follower_trajectory], checkpoint_every: 50}
leaders:
  - {id: none}
  - {id: goal-straight, name: straight, params: {step_cells: 10, dwell: 60, final_dwell: 400}}
  - {id: paper-T8, name: T8}
  # The closed-loop leader learned in the leader sim with the followers frozen (cross-entropy method ranked by
  # agents crossed, then apples); its budget of 96 sim episodes is the time it may take, nothing else.
  - id: segment-policy
    name: learned
    train: {episodes: 96, population: 8, episodes_per_candidate: 2, final_episodes: 8}
leader_eval_episodes: 4
strategist:
  # Rehearsal: every candidate pair played in the game of the map the scouts perceived, the best one kept; its
  # master policy (the paper's step 4, learned on drawn variants) is trained too and reported beside it.
  id: rehearsal
  train:
    variants: 8
    # Held out: 4 variants drawn from the variant generator with a seed used nowhere else, the actual game's map
    # and the training variants' skipped; every pair plays 8 episodes on each to find the best per variant.
    held_out: {draw: 4, seed: 7411, episodes: 8}
    scripted_followers: [food-seeking]
    pairs: [[none, zone_follower], [straight, zone_follower], [T8, zone_follower], [learned, zone_follower],
            [none, food-seeking]]
    # The score, stated once: agents crossed first (the paper's measure), apples only among pairs that tie on it.
    # The master policy's training games, the rehearsals (4 episodes of each pair in the game of the perceived
    # map: the budget's) and the report's judgement all use it.
    evaluation:
      episodes: 4
      steps: 500
      score: {lexicographic: [{metric: crossed}, {metric: apples_per_agent}]}
# The temperature baseline gets the same budget and learning rate as the followers.
baseline: {episodes: 250, steps: 300, t0: 1.0, lr: 0.003}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
