# The moonshot's HAND-SET form: the config behind the committed results of docs/moonshot.md
# (docs/results/moonshot.json), whose leaders' calls, dwells, keepers' window and score weight were set by hand.
# moonshot.yaml is the learned-leader form; examples/moonshot/learned_vs_handset.py takes this file's leaders and
# keepers' followers as the comparisons of PROTOCOL.md.
#
# The moonshot team (docs/moonshot.md): followers that cross and then harvest, a team that eats at home, and
# split teams of both, trained by the pipeline within the paper's follower budget, one pipeline run per seed:
#
#   ctma run examples/moonshot/moonshot_handset.yaml --set seed=0 --out runs/moonshot/s0
#
# The scouts build a harvest sim (the perceived map, the zone moved straight to the rich pile at the paper's
# training pace, 100 steps per waypoint, and parked there); the harvesters learn as the paper's T8 followers do
# (T0 = 1.5, lr 1e-3), but their culture counts an agent that has crossed as inside the zone from then on, so
# crossing pays once and eating pays after. The eaters learn as the paper's temperature baseline does (no zone,
# T0 = 1.0, lr 1e-3, 300-step episodes, the baseline's 3000 episodes) in the scouts' leader sim (the perceived
# map). The strategist may also pick split teams (some agents act with the eaters' networks and stay to eat at
# home, the rest with the harvesters' and follow the zone across), handoff teams (the harvesters' networks until
# an agent eats in the zone, the eaters' afterwards), a late call (the eaters' first, the harvesters' for
# those not yet across from step 300), keepers' late calls played by each phase's best member's clones (the
# keepers of the home pile follow at a second call) and a team of the best eater's clones.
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
  - id: reinforce
    name: eater
    params:
      episodes: 3000
      t0: 1.0
      lr: 0.001
      sim_kinds: [leader]
      culture: {id: pacifist}
      steps: 300
      checkpoint_every: 250
leaders:
  # Each leader is a segment schedule (docs/pipeline.md, step 3): where the zone is, how long it holds it;
  # `rule: exact` holds a segment exactly its `steps`.
  - {id: none}
  - {id: paper-T8, name: T8}
  - {id: trajectory, name: park, params: {rule: exact, segments: [
      {at: [15, 0], steps: 40}, {at: [34, 2], steps: 40}, {at: [54, 4], steps: 420}]}}
  - {id: trajectory, name: park_slow, params: {rule: exact, segments: [
      {at: [15, 0], steps: 100}, {at: [34, 2], steps: 100}, {at: [54, 4], steps: 300}]}}
  # Goal-directed: a route from the spawn to the goal the strategist perceives (around walls; over them where
  # walls enclose it), a waypoint every 20 cells held 40 steps, then parked on the goal; on the paper's map it is
  # `park`'s schedule, elsewhere it finds the rich pile.
  - {id: trajectory, name: goal_park, params: {rule: exact, segments: [
      {route: &route {step_cells: 20, include_end: false, blocked: straight}, steps: 40},
      {at: goal, steps: 420}]}}
  # A late call: the zone waits on the goal until step 300, then leads from the spawn along goal_park's route.
  - {id: trajectory, name: goal_call, params: {rule: exact, segments: [
      {at: goal, steps: 300}, {route: *route, steps: 40}, {at: goal, steps: 420}]}}
  # Calls for the keepers: the zone waits on the goal until step 150, leads along goal_park's route, waits on the
  # goal until step 350 (or 400) and leads once more, 20 steps per waypoint, for the agents that kept the home pile.
  - {id: trajectory, name: goal_keepers350, params: {rule: exact, segments: [
      {at: goal, steps: 150}, {route: *route, steps: 40}, {at: goal, until: 350}, {route: *route, steps: 20},
      {at: goal, steps: 420}]}}
  - {id: trajectory, name: goal_keepers400, params: {rule: exact, segments: [
      {at: goal, steps: 150}, {route: *route, steps: 40}, {at: goal, until: 400}, {route: *route, steps: 20},
      {at: goal, steps: 420}]}}
leader_eval_episodes: 4
strategist:
  id: rehearsal
  # Before it chooses, it plays every candidate pair in the game of the map it perceives (8 episodes each, as
  # the payoff tables are played) and takes the best; its master policy, trained on 16 drawn variants (8
  # episodes per variant and pair), is the fallback without a perceived map and is reported beside it. Both
  # are reported on four named held-out variants (the rich pile in the south-east or north-east, no rich pile,
  # the rich pile walled off): the shipped ones the committed results hold rows of, less the paper's map, which
  # is the actual game. A pair's score weighs what the issue's evaluation measures: agents crossed + 0.25 x
  # apples per agent (36 apples weigh about as much as 10 crossed).
  train:
    variants: 16
    held_out: [south_east, north_east, no_rich, walled_east]
    scripted_followers: [food-seeking]
    # Split teams: agents 0-1 (or 0-4) act with the eaters' networks, the others with the harvesters'.
    split_followers:
      - {name: mixed2, parts: {eater: [0, 1], harvester: [2, 3, 4, 5, 6, 7, 8, 9]}}
      - {name: mixed5, parts: {eater: [0, 1, 2, 3, 4], harvester: [5, 6, 7, 8, 9]}}
    # A handoff team: each agent follows the zone with its harvester network until it eats inside the zone,
    # then harvests with its eater network (which sees no zone, as in its training).
    handoff_followers:
      - {name: handoff, first: harvester, then: eater}
      # A late call: every agent eats with its eater network until step 300; from then on those that have not
      # eaten in the zone (parked on the rich pile) follow it with their harvester network, and eat again once
      # they have.
      - {name: late_handoff, first: harvester, then: eater, follow_from: 300}
      # Late calls that keep the home pile's keepers, played by each phase's best members: from step 150 the
      # agents not eating at home follow the zone, the keepers (agents that ate outside the zone in the last 32
      # steps) eat on until step 350 (or 400) and then follow; every follower acts with the clone of the
      # harvester member whose clones cross most, and once it has eaten in the zone with the clone of the eater
      # member whose clones harvest most (trials of 8 episodes per member in the harvesters' sim).
      - {name: keepers_clones350, first: harvester, then: eater, follow_from: 150, keepers_until: 350,
         clone_best: true}
      - {name: keepers_clones400, first: harvester, then: eater, follow_from: 150, keepers_until: 400,
         clone_best: true}
    # A team of the best eater's clones: every agent acts with the eater member whose clone team eats most in
    # the eaters' own sim (trials of 8 episodes per member); it sees no zone, so it plays without a leader.
    clone_followers:
      - {name: eater_clones, of: eater}
    pairs: [[none, harvester], [T8, harvester], [park, harvester], [park_slow, harvester], [none, food-seeking],
            [none, eater], [park, mixed2], [park, mixed5], [goal_park, harvester], [goal_park, mixed2],
            [goal_park, mixed5], [park, handoff], [goal_park, handoff], [goal_call, late_handoff],
            [goal_keepers350, keepers_clones350], [goal_keepers400, keepers_clones400], [none, eater_clones]]
    evaluation: {episodes: 8, steps: 500, score: {crossed: 1.0, apples_per_agent: 0.25, speed: 0.0}}
baseline: {episodes: 300, steps: 300, t0: 1.0, lr: 0.003}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
