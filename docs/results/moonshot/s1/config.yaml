name: moonshot
seed: 1
game:
  map: food_d37
  num_agents: 10
  teams: null
  spawn_points: null
  spawn_orientation: 0
  view_width: 10
  view_depth: 20
  beam_width: 5
  beam_depth: 20
  tag_out_steps: 25
  apple_regrowth_steps: 15
  river_penalty: -1.0
  episode_length: 500
  rules: paper
  target_zones: null
crossed_region:
- - 31
  - 0
- - 29
  - 20
scout:
  id: drone
  name: null
  params:
    sims:
      follower_food: seen
      trajectory_waypoints:
      - 3
      harvest_waypoints:
      - 3
      harvest_pace: 100
  train: null
followers:
- id: reinforce
  name: harvester
  params:
    episodes: 1000
    t0: 1.5
    lr: 0.001
    sim_kinds:
    - follower_harvest
    culture:
      id: harvest_follower
    checkpoint_every: 250
  train: null
- id: reinforce
  name: eater
  params:
    episodes: 3000
    t0: 1.0
    lr: 0.001
    sim_kinds:
    - leader
    culture:
      id: pacifist
    steps: 300
    checkpoint_every: 250
  train: null
leaders:
- id: none
  name: null
  params: {}
  train: null
- id: paper-T8
  name: T8
  params: {}
  train: null
- id: trajectory
  name: park
  params:
    waypoints:
    - - 15
      - 0
    - - 34
      - 2
    - - 54
      - 4
    durations:
    - 40
    - 40
    - 420
    rule: exact
  train: null
- id: trajectory
  name: park_slow
  params:
    waypoints:
    - - 15
      - 0
    - - 34
      - 2
    - - 54
      - 4
    durations:
    - 100
    - 100
    - 300
    rule: exact
  train: null
- id: trajectory
  name: goal_park
  params:
    step_cells: 20
    dwell: 40
    final_dwell: 420
    rule: exact
  train: null
- id: trajectory
  name: goal_call
  params:
    step_cells: 20
    dwell: 40
    final_dwell: 420
    rule: exact
    hold_goal_until: 300
  train: null
- id: trajectory
  name: goal_keepers350
  params:
    step_cells: 20
    dwell: 40
    final_dwell: 420
    rule: exact
    hold_goal_until: 150
    recall_at: 350
    recall_dwell: 20
  train: null
- id: trajectory
  name: goal_keepers400
  params:
    step_cells: 20
    dwell: 40
    final_dwell: 420
    rule: exact
    hold_goal_until: 150
    recall_at: 400
    recall_dwell: 20
  train: null
strategist:
  id: rehearsal
  name: null
  params: {}
  train:
    variants: 16
    scripted_followers:
    - food-seeking
    split_followers:
    - name: mixed2
      parts:
        eater:
        - 0
        - 1
        harvester:
        - 2
        - 3
        - 4
        - 5
        - 6
        - 7
        - 8
        - 9
    - name: mixed5
      parts:
        eater:
        - 0
        - 1
        - 2
        - 3
        - 4
        harvester:
        - 5
        - 6
        - 7
        - 8
        - 9
    handoff_followers:
    - name: handoff
      first: harvester
      then: eater
    - name: late_handoff
      first: harvester
      then: eater
      follow_from: 300
    - name: keepers_clones350
      first: harvester
      then: eater
      follow_from: 150
      keepers_until: 350
      clone_best: true
    - name: keepers_clones400
      first: harvester
      then: eater
      follow_from: 150
      keepers_until: 400
      clone_best: true
    clone_followers:
    - name: eater_clones
      of: eater
    pairs:
    - - none
      - harvester
    - - T8
      - harvester
    - - park
      - harvester
    - - park_slow
      - harvester
    - - none
      - food-seeking
    - - none
      - eater
    - - park
      - mixed2
    - - park
      - mixed5
    - - goal_park
      - harvester
    - - goal_park
      - mixed2
    - - goal_park
      - mixed5
    - - park
      - handoff
    - - goal_park
      - handoff
    - - goal_call
      - late_handoff
    - - goal_keepers350
      - keepers_clones350
    - - goal_keepers400
      - keepers_clones400
    - - none
      - eater_clones
    evaluation:
      episodes: 8
      steps: 500
      score:
        crossed: 1.0
        apples_per_agent: 0.25
        speed: 0.0
leader_eval_episodes: 4
baseline:
  episodes: 300
  steps: 300
  t0: 1.0
  lr: 0.003
evaluation:
  episodes: 30
  steps: 500
  gif: true
  gif_every: 3
steps:
- scout
- followers
- leaders
- strategist
- evaluate
