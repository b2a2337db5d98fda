# The CTMA pipeline on MAgent2's battle_v4: our team (red, 6 agents on a 16x16 map) against THEM (blue, played
# by a scripted opponent), every game-specific piece registered by examples/magent2/magent2_battle.py.
#
#   ctma --plugin examples/magent2/magent2_battle.py run examples/magent2/battle.yaml
#   ctma --plugin examples/magent2/magent2_battle.py run examples/magent2/battle.yaml --set followers.0.params.culture.id=warlike
name: magent2_battle
seed: 0
game:                                   # BattleConfig fields
  sim: magent2-battle-vec-v0
  env_kwargs: {map_size: 16, opponent: scripted}
  episode_length: 200
crossed_region: [[8, 0], [8, 16]]       # "crossed" = killed an opponent in THEM's half of the map
scout:
  id: map-reader                        # reads the battlefield the game declares: walls and where THEM stand
  params: {follower_length: 100, leader_length: 200, step_cells: 2, game: {env_kwargs: {opponent: scripted}}}
followers:
  - id: reinforce
    name: fighters
    params:
      episodes: 200
      t0: 1.5
      checkpoint_every: 50
      sim_kinds: [follower_static, follower_trajectory]   # both of the scout's follower sims, side by side
      culture:                          # the follower culture: the zone, and attacks on THEM
        id: battle_follower
        params: {target_reward: 1.0, them_hit_reward: 0.5}
leaders:
  - {id: none}                          # no zone: the flat team
  - {id: goal-straight, name: charge, params: {step_cells: 2, dwell: 10, final_dwell: 200}}
  - {id: goal-east-then-south, name: flank, params: {step_cells: 2, dwell: 10, final_dwell: 200}}
leader_eval_episodes: 4
strategist:
  id: simulate                          # plays every pair against THEM in the leader's battle: most kills wins
  train: {sims: [leader], episodes: 4, steps: 200, objective: [success, food]}
baseline: {episodes: 200, steps: 200, t0: 1.0}
evaluation: {episodes: 16, steps: 200, gif: false}
