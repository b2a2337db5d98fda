# Hundreds of agents trained with one network for the team: 256 red agents on an 80x80 battlefield against a
# scripted THEM, REINFORCE with learn.network_groups: team (one network per team; null: one per agent).
#
#   ctma --plugin examples/magent2/magent2_battle.py train examples/magent2/train_team_network.yaml
#   ctma --plugin examples/magent2/magent2_battle.py train examples/magent2/train_team_network.yaml --set learn.network_groups=null
name: battle_team_network
seed: 0
episodes: 100
steps: 200
env:                                    # BattleConfig fields
  sim: magent2-battle-vec-v0
  env_kwargs: {map_size: 80, opponent: scripted}
culture: {id: warlike}                  # paid for hits on THEM
zones: {kind: none}
learn: {network_groups: team, t0: 1.5}
crossed_region: [[40, 0], [40, 80]]     # "crossed" = a kill in THEM's half
checkpoint_every: 25
evaluation: {kind: baseline, episodes: 4, steps: 200, crossed_region: [[40, 0], [40, 80]]}
