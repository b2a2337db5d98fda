# The moonshot team (docs/moonshot.md): followers that cross and then harvest, trained by the pipeline at
# a third of the paper's follower budget (1000 episodes of 500 steps), one pipeline run per seed:
#
#   ctma run examples/moonshot.yaml --set seed=0 --out runs/moonshot/s0
#
# The scouts build a harvest sim (the perceived map, the zone moved straight to the rich pile at the paper's
# training pace, 100 steps per waypoint, and parked there); the followers learn as the paper's T8 followers do
# (T0 = 1.5, lr 1e-3), but their culture counts an agent that has crossed as inside the zone from then on, so
# crossing pays once and eating pays after.
name: moonshot
seed: 0
game: {map: food_d37, rules: paper}
scout:
  id: drone
  params: {sims: {follower_food: seen, trajectory_waypoints: [3], harvest_waypoints: [3], harvest_pace: 100}}
followers:
  - id: reinforce
    name: harvester
    params:
      episodes: 1000
      t0: 1.5
      lr: 0.001
      sim_kinds: [follower_harvest]
      culture: {id: harvest_follower}
      checkpoint_every: 250
leaders:
  - {id: none}
  - {id: paper-T8, name: T8}
  - {id: trajectory, name: park, params: {waypoints: [[15, 0], [34, 2], [54, 4]], durations: [40, 40, 420], rule: exact}}
  - {id: trajectory, name: park_slow, params: {waypoints: [[15, 0], [34, 2], [54, 4]], durations: [100, 100, 300], rule: exact}}
leader_eval_episodes: 4
strategist:
  id: master-policy
  # Trained on 16 drawn variants (8 episodes per variant and pair), reported on the default held-out ones (the
  # paper's map, the rich pile in the south-east or north-east, no rich pile, the rich pile walled off). A pair's score weighs what the issue's
  # evaluation measures: agents crossed + 0.25 x apples per agent (36 apples weigh about as much as 10 crossed).
  train:
    variants: 16
    scripted_followers: [food-seeking]
    pairs: [[none, harvester], [T8, harvester], [park, harvester], [park_slow, harvester], [none, food-seeking]]
    evaluation: {episodes: 8, steps: 500, score: {crossed: 1.0, apples_per_agent: 0.25, speed: 0.0}}
baseline: {episodes: 300, steps: 300, t0: 1.0, lr: 0.003}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
