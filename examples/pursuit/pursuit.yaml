# The CTMA pipeline on PettingZoo SISL's pursuit_v6 (examples/pursuit/pursuit.py registers the game; every role
# and culture here is a built-in that works with any grid game).
#
#   python examples/pursuit/pursuit.py --tiny      # every step at a smoke-test budget
#   ctma --plugin examples/pursuit/pursuit.py run examples/pursuit/pursuit.yaml
name: pursuit
seed: 0
game:                                   # the actual game: PursuitConfig fields
  sim: pursuit-vec-v0
  env_kwargs: {}                        # pursuit_v6's keyword arguments (its defaults: 8 pursuers, 30 evaders)
  episode_length: 500
crossed_region: [[0, 0], [16, 16]]      # "crossed" = took part in a catch, anywhere on the 16x16 map
scout:                                  # reads the map (the obstacle, the evaders), builds copies of the game
  id: map-reader
  params: {follower_length: 100, leader_length: 200}
followers:
  - id: reinforce
    name: pursuers
    params:
      episodes: 100
      t0: 1.5
      checkpoint_every: 50
      culture:                          # +1 per step inside the target zone, no laser in this game
        id: pacifist_follower
        params: {laser_penalty: 0.0, target_reward: 1.0}
leaders:
  - {id: none}
  - {id: goal-straight, name: straight, params: {step_cells: 3, dwell: 20, final_dwell: 200}}
  - id: feedback                        # learned in the leader sim (CEM) with the followers frozen
    name: learned
    train: {generations: 3, population: 6, episodes_per_candidate: 1, final_episodes: 2, steps: 200}
leader_eval_episodes: 4
strategist:                             # plays each pair in the scout's leader sim: most catches taken part in
  id: simulate
  train: {sims: [leader], episodes: 4, objective: [success, food]}
baseline: {episodes: 100, steps: 200, t0: 1.0, culture: {id: individualist}}
evaluation: {episodes: 16, steps: 200, gif: false}
