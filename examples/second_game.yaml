# The CTMA pipeline on a second game that is not a Crossing map: Gathering (examples/second_game.py), where a
# gem is collected only when at least two agents stand around it.
#
#   python examples/second_game.py --tiny       # every step at a smoke-test budget
#   python examples/second_game.py              # this file's budget
#   ctma --plugin examples/second_game.py run examples/second_game.yaml
#
# The game and every role not built in (walker, gathering-reinforce, rally) and the culture
# gathering_follower are registered by examples/second_game.py; `none` and `goal-straight` are built-in
# leaders, which lead on any game whose config has a map, and `simulate` the built-in strategist for any game.
name: gathering
seed: 0
game:                                  # the actual game: GatheringConfig fields
  sim: gathering-vec-v0                # which registered game
  map: maps/gathering.txt              # relative to this file
  num_agents: 4
  quorum: 2
  episode_length: 200
crossed_region: [[12, 0], [12, 10]]    # "crossed" = took part in collecting a gem east of the wall's end
scout:
  id: walker
  params: {steps: 400, follower_length: 120, leader_length: 200}
followers:
  - id: gathering-reinforce
    name: gatherers
    params: {episodes: 200, t0: 1.5, lr: 0.001, checkpoint_every: 50}
leaders:
  - {id: none}
  - {id: goal-straight, name: straight, params: {step_cells: 3, dwell: 15, final_dwell: 200}}
  - {id: rally, name: rally, params: {quorum: 0.75, max_wait: 20}}
leader_eval_episodes: 4
strategist:                            # every pair played in the walker's leader sim (the perceived map):
  id: simulate                         # the most agents gathered, then the most gems per agent
  train: {sims: [leader], episodes: 4, steps: 200, objective: [success, food]}
baseline: {episodes: 200, steps: 200, t0: 1.0}
evaluation: {episodes: 16, steps: 200, gif: false}
