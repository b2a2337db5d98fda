# The moonshot team with a LEARNED leader (docs/moonshot.md, "The learned leader"), one pipeline run per seed:
#
#   ctma run examples/moonshot/moonshot.yaml --set seed=100 --out runs/moonshot_learned/s100
#
# No call step, window, dwell or score weight is set by hand. The scouts, the harvesters and the eaters are those
# of the hand-set form (moonshot_handset.yaml, behind the committed results). The leader is a `segment-policy`
# leader: it sees what a drone over the map sees (the followers' positions, the food it perceives, the step) and
# decides, segment by segment, which target the zone goes to (the goal or a food pile it sees), along which
# route, and how many followers each segment waits for; its parameters are learned by the cross-entropy method in
# the scouts' leader sim, within a budget of sim episodes, leading the team it will lead (frozen). Its followers
# switch between their networks by rules over what each agent perceives: an agent acts with its eater network
# (which sees no zone) while it does not see the zone, follows the zone with its harvester network while it sees
# it, and eats with its eater network once it has eaten inside the zone: the leader calls an agent by bringing
# the zone into its view. The strategist's score is the evaluation's objective: agents crossed up to 9.5 first,
# then apples per agent. PROTOCOL.md freezes how it is judged against the hand-set leaders.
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
  # The learned leader. Its training budget is stated in sim episodes: 1024 = 15 generations x 16 candidates x 4
  # episodes + 64 episodes of the learned policy, in the scouts' leader sim (500 steps).
  - id: segment-policy
    name: learned
    train:
      episodes: 1024
      population: 16
      episodes_per_candidate: 4
      final_episodes: 64
      # The frozen team it learns to lead: the followers' own networks, switched by the same rules as the
      # strategist's `called` team below (the `called_clones` team plays them with the trials' best members).
      team:
        policies:
          harvester: {candidate: harvester}
          eater: {candidate: eater, view: hide-zone}
        table:
          - agents: all
            use: harvester
            switch:
              - {when: ate-in-zone, use: eater}
              - {when: {id: not, params: {rule: sees-zone}}, use: eater}
leader_eval_episodes: 4
strategist:
  id: rehearsal
  # Before it chooses, it plays every candidate pair in the game of the map it perceives (8 episodes each) and
  # takes the best by the evaluation's objective; its master policy, trained on 16 drawn variants, is the
  # fallback without a perceived map and is reported beside it. Every pair is led by the learned leader: the
  # team's result rests on it.
  train:
    variants: 16
    # The called teams: each agent eats with its eater network while it does not see the zone, follows the zone
    # with its harvester network while it does, and eats with its eater network once it has eaten in the zone.
    # `called_clones` plays each phase with its best member's clones (trials of 8 episodes per member in the
    # harvesters' sim, on the strategist's seeds); agents not yet handed off eat with their own eater networks.
    handoff_followers:
      - {name: called, first: harvester, then: eater, follow_when: sees-zone}
      - {name: called_clones, first: harvester, then: eater, follow_when: sees-zone, clone_best: true}
    pairs: [[learned, harvester], [learned, called], [learned, called_clones]]
    evaluation:
      episodes: 8
      steps: 500
      score: {lexicographic: [{metric: crossed, at_least: 9.5}, {metric: apples_per_agent}]}
baseline: {episodes: 300, steps: 300, t0: 1.0, lr: 0.003}
evaluation: {episodes: 30, steps: 500, gif: true, gif_every: 3}
