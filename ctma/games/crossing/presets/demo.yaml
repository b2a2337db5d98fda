# The `ctma demo` pipeline: every CTMA step on the paper's Crossing at a budget that fits about ten minutes
# on 2 CPU cores. Scale the episode counts up for real results (see docs/results.md).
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
  - id: feedback
    name: learned
    train: {generations: 4, population: 8, episodes_per_candidate: 1, final_episodes: 4, steps: 500}
leader_eval_episodes: 4
strategist:
  id: master-policy
  train:
    variants: 6
    held_out: [food_d37, south_east, no_rich]
    scripted_followers: [food-seeking]
    pairs: [[none, zone_follower], [straight, zone_follower], [T8, zone_follower], [learned, zone_follower],
            [none, food-seeking]]
    evaluation: {episodes: 2, steps: 500}
# The temperature baseline gets the same budget and learning rate as the followers.
baseline: {episodes: 250, steps: 300, t0: 1.0, lr: 0.003}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
