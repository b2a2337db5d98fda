# The CTMA pipeline on a new game: the Crossing with a wall between the spawn and the rich pile.
#
#   python examples/extend_custom_game.py --tiny       # smoke test, about a minute
#   python examples/extend_custom_game.py              # this file's budget
#
# Every role and the culture are chosen by registry id. `doorway` (a leader) and `pacifist_explorer` (a
# culture) are not built in: examples/extend_custom_game.py registers them, so run this file through it.
name: walled_crossing
seed: 0
game:                           # the actual game (CrossingConfig fields)
  map: maps/walled_crossing.txt # relative to this file
  rules: paper
crossed_region: [[37, 0], [23, 20]]   # "crossed" = ate an apple east of the wall
scout:
  id: drone                     # flies over the wall: it sees the whole map from the air
  params: {view: 11}
followers:
  - id: reinforce
    name: explorers
    params:
      episodes: 150
      t0: 1.5
      steps: 600
      sim_kinds: [follower_trajectory]
      checkpoint_every: 50
      culture:                  # the new culture, selected by id
        id: pacifist_explorer
        params: {laser_penalty: -1.0, visit_bonus: 0.05, target_reward: 5.0}
leaders:
  - {id: none}
  - {id: goal-straight, name: straight, params: {step_cells: 10, dwell: 60, final_dwell: 400}}
  - {id: doorway, name: doorway, params: {step_cells: 10, dwell: 60, door_dwell: 120, final_dwell: 400}}
  - id: feedback                # learned in the leader sim (CEM) with the followers frozen
    name: learned
    train: {generations: 4, population: 8, episodes_per_candidate: 1, final_episodes: 4, steps: 500}
leader_eval_episodes: 4
strategist:
  id: master-policy
  train:
    variants: [barrier_east, walled_east, food_d37, south_east]
    held_out: [north_east, no_rich]   # neither the actual game's map nor a training variant
    scripted_followers: [food-seeking]
    pairs: [[none, explorers], [straight, explorers], [doorway, explorers], [learned, explorers],
            [none, food-seeking]]
    evaluation: {episodes: 2, steps: 500}
baseline: {episodes: 150, steps: 300, t0: 1.0}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
