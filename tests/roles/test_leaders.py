"""Leaders: paper presets, goal-directed trajectories, the feedback leader, CEM, the drone leader, eval."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.games.crossing.config import PAPER_CROSSED_REGION, CrossingConfig
from ctma.games.crossing.scripted import ZoneSeekingActor
from ctma.games.crossing.types import CrossingEvents
from ctma.games.crossing.variants import VariantSpec, make_variant
from ctma.roles.leaders import (
    PATH_SHAPES,
    CEMConfig,
    DroneLeader,
    DroneTrainConfig,
    FeedbackLeader,
    LeaderBase,
    LeaderMap,
    LeaderScore,
    NoLeader,
    TrajectoryLeader,
    evaluate_leader,
    followers_with_zone,
    line_cells,
    plan_route,
    rollout_leader,
    train_drone_leader,
    train_feedback_leader,
    waypoints_every,
)
from ctma.roles.world import Problem
from ctma.sims.zones import PAPER_TRAJECTORY_NAMES, paper_trajectory

Z = (5, 5)
PAPER = CrossingConfig()


def zone_seekers(num_envs: int, seed: int) -> ZoneSeekingActor:
    return ZoneSeekingActor(seed=seed)


def tiny_sim() -> tuple[CrossingConfig, tuple[int, int], tuple]:
    """A 30x12 field, 4 agents, a radius-1 rich pile in the east: small enough for a few-second CEM."""
    variant = make_variant(
        VariantSpec(
            kind="rich_pile",
            parameters={
                "place": "east",
                "radius": 1,
                "offset": (0, 0),
                "small_pile": (10, 5),
                "small_size": (3, 1),
                "width": 30,
                "height": 12,
            },
        )
    )
    config = variant.config(num_agents=4, episode_length=200)
    x0, y0 = variant.rich_region[0]
    return config, (x0 - 1, y0 - 1), variant.rich_region


def events_at(positions: np.ndarray) -> CrossingEvents:
    """Crafted events: only positions matter (in_target_zone all False, so the leader must use positions)."""
    positions = np.asarray(positions)
    shape = positions.shape[:2]
    false = np.zeros(shape, dtype=bool)
    zeros = np.zeros(shape, dtype=np.int64)
    return CrossingEvents(false, false, false, false, false, zeros, zeros, positions, zeros)


# ---------------------------------------------------------------------------------------------- trajectories


@pytest.mark.parametrize("name", PAPER_TRAJECTORY_NAMES)
def test_presets_reproduce_the_paper_zones_at_every_frame(name: str) -> None:
    leader = TrajectoryLeader(preset=name)
    leader.reset(num_envs=3)
    reference = paper_trajectory(name, mode="eval")
    assert leader.length == reference.length
    for frame in range(reference.length):
        assert leader.zones(frame) == [reference.zone_at(frame)] * 3


def test_preset_zones_at_exact_frames() -> None:
    t8 = registry.make("leader", "paper-T8")
    t8.reset(num_envs=1)
    assert [t8.zone(f) for f in (0, 98, 99, 198, 199, 599)] == [
        ((15, 0), Z),
        ((15, 0), Z),
        ((35, 2), Z),
        ((35, 2), Z),
        ((55, 5), Z),
        ((55, 5), Z),
    ]
    t1 = TrajectoryLeader(preset="T1")
    t1.reset(env_config=PAPER)
    assert [t1.zone(f) for f in (0, 99, 199, 299, 399, 498, 499, 899)] == [
        ((10, 3), Z),
        ((20, 5), Z),
        ((30, 5), Z),
        ((40, 5), Z),
        ((50, 5), Z),
        ((50, 5), Z),
        ((55, 5), Z),
        ((55, 5), Z),
    ]
    train = TrajectoryLeader(preset="T7", mode="train")
    train.reset(env_config=PAPER)
    assert train.length == 600 and train.zone(299) == ((55, 5), Z) and train.zone(298) == ((45, 5), Z)


@pytest.mark.parametrize("shape", PATH_SHAPES)
@pytest.mark.parametrize("goal", [(54, 4), (52, 13), (3, 6), (57, 17)])
def test_goal_directed_trajectories_end_on_the_goal(shape: str, goal: tuple[int, int]) -> None:
    leader = TrajectoryLeader(shape=shape, goal=goal, step_cells=10, dwell=50, final_dwell=200)
    leader.reset(env_config=PAPER)
    fitted = (min(goal[0], 55), min(goal[1], 15))  # the zone must lie on the 60x20 map
    traj = leader.trajectory
    assert traj.waypoints[-1] == fitted
    assert leader.zone(traj.length - 1) == (fitted, Z)
    start = LeaderMap.from_config(PAPER).spawn_corner(Z)
    for (ax, ay), (bx, by) in zip([start, *traj.waypoints], traj.waypoints, strict=False):
        assert max(abs(bx - ax), abs(by - ay)) <= 10
        assert 0 <= bx <= 55 and 0 <= by <= 15
    assert traj.durations == tuple([50] * (len(traj.waypoints) - 1) + [200])


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # the late-call fields, deprecated
def test_a_late_call_holds_the_zone_on_the_goal_then_leads_from_the_start() -> None:
    plain = TrajectoryLeader(goal=(54, 4), step_cells=20, dwell=40, final_dwell=420, rule="exact")
    call = TrajectoryLeader(goal=(54, 4), step_cells=20, dwell=40, final_dwell=420, rule="exact", hold_goal_until=300)
    plain.reset(env_config=PAPER)
    call.reset(env_config=PAPER)
    assert call.trajectory.waypoints == ((54, 4), *plain.trajectory.waypoints)
    assert call.trajectory.durations == (300, *plain.trajectory.durations)
    assert call.zone(0) == call.zone(299) == ((54, 4), Z)  # parked on the goal until the call
    assert call.zone(300) == plain.zone(0)  # then the plain route from its start, at its pace
    assert call.zone(300 + 40) == plain.zone(40)
    with pytest.raises((ConfigError, ValueError), match="hold_goal_until goes with a goal-directed trajectory"):
        TrajectoryLeader(preset="T8", hold_goal_until=100)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # the late-call fields, deprecated
def test_a_recall_leads_along_the_route_again_for_the_keepers() -> None:
    plain = TrajectoryLeader(goal=(54, 4), step_cells=20, dwell=40, final_dwell=420, rule="exact")
    recall = TrajectoryLeader(
        goal=(54, 4),
        step_cells=20,
        dwell=40,
        final_dwell=420,
        rule="exact",
        hold_goal_until=150,
        recall_at=350,
        recall_dwell=20,
    )
    plain.reset(env_config=PAPER)
    recall.reset(env_config=PAPER)
    route = plain.trajectory.waypoints
    lead = 40 * (len(route) - 1)  # the first lead's steps before it parks on the goal
    assert recall.trajectory.waypoints == ((54, 4), *route, *route)
    assert recall.zone(149) == ((54, 4), Z) and recall.zone(150) == plain.zone(0)  # the first call
    assert recall.zone(150 + lead) == recall.zone(349) == ((54, 4), Z)  # back on the goal, waiting
    assert recall.zone(350) == plain.zone(0) and recall.zone(350 + 20) == plain.zone(40)  # the recall, faster
    assert recall.zone(350 + 20 * (len(route) - 1)) == ((54, 4), Z)
    once = TrajectoryLeader(
        goal=(54, 4), step_cells=20, dwell=40, final_dwell=420, rule="exact", hold_goal_until=150, recall_at=150
    )
    call = TrajectoryLeader(goal=(54, 4), step_cells=20, dwell=40, final_dwell=420, rule="exact", hold_goal_until=150)
    once.reset(env_config=PAPER)
    call.reset(env_config=PAPER)
    assert once.trajectory.waypoints == call.trajectory.waypoints  # a recall at the call is one call
    assert once.trajectory.durations == call.trajectory.durations
    early = TrajectoryLeader(
        goal=(54, 4), step_cells=20, dwell=40, rule="exact", hold_goal_until=150, recall_at=150 + lead
    )
    # the recall's wait on the goal (segment 2) would begin after the step it is to end at
    with pytest.raises(
        ConfigError,
        match=f"segment 2 of schedule 'goal-straight' holds until step {150 + lead} but "
        f"begins at step {150 + lead} .*; allowed: until > {150 + lead}",
    ):
        early.reset(env_config=PAPER)
    with pytest.raises((ConfigError, ValueError), match="recall_at goes with hold_goal_until"):
        TrajectoryLeader(goal=(54, 4), recall_at=300)
    with pytest.raises((ConfigError, ValueError), match="must not come before hold_goal_until"):
        TrajectoryLeader(goal=(54, 4), hold_goal_until=300, recall_at=200)


def test_goal_from_the_problem_and_explicit_waypoints() -> None:
    leader = registry.make("leader", "goal-straight")
    leader.reset(Problem(goal=(54, 4), goal_zone=((54, 4), Z), map_size=(60, 20)), env_config=PAPER)
    assert leader.trajectory.waypoints[-1] == (54, 4)
    explicit = TrajectoryLeader(waypoints=[(10, 0), (30, 5)], durations=[20, 30], rule="exact")
    explicit.reset(env_config=PAPER)
    assert explicit.zone(19) == ((10, 0), Z) and explicit.zone(20) == ((30, 5), Z)


def test_route_leads_through_the_gap_of_a_barrier() -> None:
    variant = make_variant("barrier_east")  # wall at x = 30 except y 16..17
    leader_map = LeaderMap.from_config(variant.config())
    route = plan_route((2, 0), (54, 4), leader_map, Z)
    centres = [(x + 2, y + 2) for x, y in route.path]
    assert not any(leader_map.walls[c] for c in centres)
    assert any(x == 30 and 16 <= y <= 17 for x, y in centres)
    for (ax, ay), (bx, by) in zip(route.path, route.path[1:], strict=False):
        assert max(abs(bx - ax), abs(by - ay)) == 1
    points = waypoints_every(route.path, 10, route.bends)
    assert all(route.path[b] in points for b in route.bends[1:])  # every bend is a waypoint


def test_line_cells_are_8_connected_and_symmetric() -> None:
    cells = line_cells((0, 0), (7, 3))
    assert cells[0] == (0, 0) and cells[-1] == (7, 3) and len(cells) == 8
    assert line_cells((7, 3), (0, 0)) == cells[::-1]


# ---------------------------------------------------------------------------------------------- feedback
# leader


def test_feedback_leader_holds_without_followers_and_advances_with_them() -> None:
    leader = FeedbackLeader(
        goal=(54, 4),
        start_cells=0,
        min_dwell=3,
        max_wait=50,
        advance_fraction=0.5,
        cells_per_advance=2,
        near_radius=0,
    )
    leader.reset(num_envs=2, env_config=PAPER)
    path = leader.path()
    zones = leader.zones(0, None)
    assert zones == [(path[0], Z)] * 2
    absent = np.full((2, 10, 2), -1)
    for frame in range(1, 50):  # nobody with the zone: it waits (patience is 50 steps)
        assert leader.zones(frame, events_at(absent)) == [(path[0], Z)] * 2
    assert leader.zones(50, events_at(absent)) == [(path[2], Z)] * 2  # patience ran out

    leader.reset(num_envs=2)
    leader.zones(0, None)
    (x, y), _ = (path[0], Z)
    inside = np.tile(np.array([x + 1, y + 1]), (2, 10, 1))
    inside[1, :6] = -1  # env 1: only 4 of 10 with the zone, below the 50% threshold
    out = [leader.zones(frame, events_at(inside)) for frame in (1, 2, 3)]
    assert out[0][0] == out[1][0] == (path[0], Z)  # the minimum dwell holds it two steps
    assert out[2][0] == (path[2], Z) and out[2][1] == (path[0], Z)


def test_feedback_leader_counts_followers_near_the_zone_and_in_zone_flags() -> None:
    rects = np.array([[10, 0, 5, 5], [10, 0, 5, 5], [0, 0, 0, 0]])
    positions = np.array([[[16, 2], [9, 9]], [[15, 2], [-1, -1]], [[0, 0], [1, 1]]])
    assert followers_with_zone(rects, positions, radius=0).tolist() == [0, 0, 0]
    assert followers_with_zone(rects, positions, radius=1).tolist() == [0, 1, 0]
    assert followers_with_zone(rects, positions, radius=2).tolist() == [1, 1, 0]
    flags = events_at(positions)
    flags.in_target_zone = np.array([[False, True], [False, False], [True, True]])
    assert followers_with_zone(rects, flags, radius=0).tolist() == [1, 0, 0]  # no zone: nobody counts


def test_feedback_population_plays_one_member_per_block() -> None:
    slow = {
        "goal": (54, 4),
        "start_cells": 0,
        "min_dwell": 1,
        "advance_fraction": 0.0,
        "cells_per_advance": 1,
    }
    fast = {**slow, "cells_per_advance": 3}
    leader = FeedbackLeader.population([slow, fast])
    leader.reset(num_envs=4, env_config=PAPER)
    leader.zones(0, None)
    zones = leader.zones(1, events_at(np.full((4, 10, 2), -1)))
    path = leader.path()
    assert zones == [(path[1], Z), (path[1], Z), (path[3], Z), (path[3], Z)]
    with pytest.raises(ValueError, match="multiple of 2"):
        leader.reset(num_envs=3)


def test_feedback_leader_must_be_called_frame_by_frame() -> None:
    leader = FeedbackLeader(goal=(54, 4))
    leader.reset(num_envs=1)
    leader.zones(0)
    with pytest.raises(RuntimeError, match="closed-loop.*expected frame 1, got 5"):
        leader.zones(5)


def test_feedback_leader_lifts_the_zone_after_the_final_dwell() -> None:
    leader = FeedbackLeader(goal=(20, 0), start=(18, 0), start_cells=5, final_dwell=3)
    leader.reset(num_envs=1, env_config=PAPER)
    assert leader.zone(0) == ((20, 0), Z)
    assert [leader.zone(f) for f in (1, 2, 3, 4)] == [((20, 0), Z), ((20, 0), Z), None, None]


def test_cem_improves_on_its_initial_population_and_is_reproducible() -> None:
    config, goal, region = tiny_sim()
    cem = CEMConfig(generations=5, population=16, episodes_per_candidate=2, final_episodes=16, seed=0)
    result = train_feedback_leader(config, zone_seekers, cem, goal=goal, crossed_region=region)
    assert result.final_score > result.initial_score
    assert len(result.history) == 5 and result.config.goal == goal
    again = train_feedback_leader(config, zone_seekers, cem, goal=goal, crossed_region=region)
    assert again.config == result.config and again.history == result.history
    assert again.final_score == result.final_score
    json.dumps(result.to_dict())


def test_cem_config_rejects_unknown_parameters() -> None:
    with pytest.raises(ConfigError, match="cannot learn 'speed'"):
        train_feedback_leader(PAPER, zone_seekers, {"bounds": {"speed": (0, 1)}}, goal=(54, 4))
    with pytest.raises(ConfigError, match="both fixed and learned"):
        train_feedback_leader(PAPER, zone_seekers, {"fixed": {"via_u": 0.2}}, goal=(54, 4))


# ---------------------------------------------------------------------------------------------- drone leader


def test_drone_leader_moves_one_cell_per_decision_and_round_trips() -> None:
    leader = DroneLeader(goal=(54, 4), decision_every=5, init_seed=1)
    leader.reset(num_envs=3, env_config=PAPER, seed=0)
    previous = [z[0] for z in leader.zones(0)]
    absent = events_at(np.full((3, 10, 2), -1))
    for frame in range(1, 40):
        current = [z[0] for z in leader.zones(frame, absent)]
        for (ax, ay), (bx, by) in zip(previous, current, strict=True):
            moved = abs(bx - ax) + abs(by - ay)
            assert moved <= 1 and (moved == 0 or frame % 5 == 0)
        previous = current
    data = json.loads(json.dumps(leader.state_dict()))
    clone = LeaderBase.from_state_dict(data)
    assert isinstance(clone, DroneLeader)
    features = leader.features(absent)
    assert np.allclose(clone.net(features).detach(), leader.net(features).detach())


def test_drone_training_runs_and_is_reproducible() -> None:
    config, goal, region = tiny_sim()
    settings = DroneTrainConfig(iterations=2, num_envs=4, steps=100, final_episodes=2, seed=5)
    first = train_drone_leader(config, zone_seekers, settings, goal=goal, crossed_region=region)
    second = train_drone_leader(config, zone_seekers, settings, goal=goal, crossed_region=region)
    assert first.history == second.history and first.config.weights == second.config.weights
    assert isinstance(first.leader(greedy=True), DroneLeader)


# ---------------------------------------------------------------------------------------------- evaluation,
# artifacts, errors


def test_evaluate_leader_reports_the_crossing_metrics() -> None:
    leader = TrajectoryLeader(preset="T8")
    result = evaluate_leader(leader, zone_seekers, PAPER, episodes=4, steps=600, seed=0)
    for key in (
        "crossed_mean",
        "crossed_ci",
        "apples_per_agent_mean",
        "apples_per_agent_ci",
        "first_crossing_mean",
        "majority_crossing_mean",
        "score_mean",
    ):
        assert key in result
    assert result["crossed_mean"] > 3 and len(result["crossed"]) == 4
    assert result == evaluate_leader(leader, zone_seekers, PAPER, episodes=4, steps=600, seed=0)
    none = evaluate_leader(NoLeader(), zone_seekers, PAPER, episodes=2, steps=50, crossed_region=None)
    assert none["with_zone_mean"] == 0.0 and none["crossed_mean"] == 0.0 and none["first_crossing_mean"] is None


def test_rollout_sets_each_envs_own_zone() -> None:
    leader = FeedbackLeader.population(
        [
            {"goal": (54, 4), "start_cells": 0, "advance_fraction": 0.0, "min_dwell": 1},
            {"goal": (54, 4), "start_cells": 0, "advance_fraction": 1.0, "min_dwell": 1, "max_wait": 1000},
        ]
    )
    rollout = rollout_leader(leader, zone_seekers, PAPER, num_envs=2, steps=80)
    assert rollout.steps == 80
    assert leader.arrival_frames[0] >= 0 and leader.arrival_frames[1] == -1


@pytest.mark.parametrize(
    "leader",
    [
        NoLeader(),
        TrajectoryLeader(preset="T3"),
        TrajectoryLeader(shape="south_then_east", goal=(50, 10)),
        FeedbackLeader(goal=(54, 4), via_u=0.9),
        FeedbackLeader.population([{"goal": (54, 4)}, {"goal": (50, 5)}]),
    ],
)
def test_state_dict_round_trips_through_json(leader: LeaderBase) -> None:
    data = json.loads(json.dumps(leader.state_dict()))
    clone = LeaderBase.from_state_dict(data)
    assert type(clone) is type(leader) and clone.state_dict() == leader.state_dict()
    leader.reset(num_envs=2, env_config=PAPER)
    clone.reset(num_envs=2, env_config=PAPER)
    assert leader.zones(0) == clone.zones(0)


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(KeyError, match="unknown leader id 'wizard'.*registered leader ids: .*feedback"):
        registry.make("leader", "wizard")
    with pytest.raises(ConfigError, match=r"goal \(70, 4\) is off the 60x20 map"):
        TrajectoryLeader(goal=(70, 4)).reset(env_config=PAPER)
    with pytest.raises(ConfigError, match=r"goal \(10, -1\) is off"):
        FeedbackLeader().reset(Problem(goal=(10, -1)), env_config=PAPER)
    with pytest.raises(ConfigError, match="unknown trajectory preset 'T9'"):
        TrajectoryLeader(preset="T9")
    with pytest.raises(ConfigError, match="has no goal"):
        TrajectoryLeader().reset(env_config=PAPER)
    with pytest.raises(ConfigError, match="advance_fraction"):
        FeedbackLeader(advance_fraction=1.5)
    with pytest.raises(ConfigError, match="not a leader state"):
        LeaderBase.from_state_dict({"format": "something else"})
    with pytest.raises(ValueError, match="num_envs must be an int >= 1"):
        NoLeader().reset(num_envs=0)


# ---------------------------------------------------------------------------------------------- the interface


def test_calls_out_of_order_raise_instead_of_resetting() -> None:
    """Zones before reset() are an error, not a silent episode on the paper's map."""
    for leader in (TrajectoryLeader(preset="T8"), FeedbackLeader(goal=(54, 4)), NoLeader()):
        with pytest.raises(RuntimeError, match=r"called before reset\(\)"):
            leader.zone_array(0)
        with pytest.raises(RuntimeError, match=r"before reset\(\)"):
            leader.zone(0)
    with pytest.raises(RuntimeError, match="call reset"):
        FeedbackLeader(goal=(54, 4)).path()
    with pytest.raises(TypeError, match="takes a Problem or None, got 3.*num_envs="):
        NoLeader().reset(3)  # type: ignore[arg-type]


class HoldGoalLeader(LeaderBase):
    """A user's leader written on the public hooks: the zone sits on the goal, lifted every other frame."""

    def begin_episodes(self) -> None:
        self.begun = self.num_envs

    def plan_zones(self, frame: int, events: object) -> np.ndarray:
        (x, y), (w, h) = self.goal_corner(), self.zone_size
        rows = np.tile(np.array([x, y, w, h], dtype=np.int64), (self.num_envs, 1))
        return rows if frame % 2 == 0 else np.zeros_like(rows)


def test_a_leader_on_the_public_hooks_plays_and_restores_through_the_registry() -> None:
    registry.register("leader", "test-hold-goal", HoldGoalLeader, override=True)
    HoldGoalLeader.id = "test-hold-goal"
    leader = HoldGoalLeader(goal=(54, 4))
    leader.reset(Problem(goal=(10, 10)), num_envs=3, env_config=PAPER)
    assert leader.begun == 3
    assert leader.zones(0) == [((54, 4), Z)] * 3 and leader.zones(1) == [None] * 3
    rollout = rollout_leader(leader, zone_seekers, PAPER, num_envs=2, steps=20)
    assert rollout.with_zone.shape == (2,)
    data = json.loads(json.dumps(leader.state_dict()))
    assert data["id"] == "test-hold-goal"
    clone = LeaderBase.from_state_dict(data)
    assert type(clone) is HoldGoalLeader and clone.config == leader.config
    with pytest.raises(ConfigError, match="holds a HoldGoalLeader.*not a FeedbackLeader"):
        FeedbackLeader.from_state_dict(data)
    with pytest.raises(ConfigError, match="unknown leader id 'no-such-leader'.*import the module"):
        LeaderBase.from_state_dict({**data, "id": "no-such-leader"})
    with pytest.raises(ConfigError, match="has no registry id.*register_role"):
        LeaderBase.from_state_dict({**data, "id": ""})


def test_plan_zones_of_the_wrong_shape_is_an_error() -> None:
    class Broken(LeaderBase):
        def plan_zones(self, frame: int, events: object) -> np.ndarray:
            return np.zeros((1, 4), dtype=np.int64)

    leader = Broken()
    leader.reset(num_envs=2, env_config=PAPER)
    with pytest.raises(ValueError, match=r"plan_zones\(\) returned shape \(1, 4\), expected \(2, 4\)"):
        leader.zone_array(0)


def test_leader_score_weights() -> None:
    config, goal, region = tiny_sim()
    rollout = rollout_leader(FeedbackLeader(goal=goal), zone_seekers, config, 2, 200, region)
    only_crossed = LeaderScore(crossed=1.0, apples_per_agent=0.0, speed=0.0).per_env(rollout)
    assert np.array_equal(only_crossed, rollout.crossed)


def test_single_episode_zone_takes_one_envs_perception() -> None:
    leader = FeedbackLeader(goal=(54, 4), start_cells=0, min_dwell=1, advance_fraction=1.0, near_radius=0)
    leader.reset(Problem(goal=(54, 4)), env_config=PAPER)
    start = leader.zone(0)
    (x, y), _ = start
    assert leader.zone(1, np.full((10, 2), -1)) == start  # positions (N, 2): nobody there
    assert leader.zone(2, np.tile([x, y], (10, 1))) != start  # everyone in the zone: it advances
    leader.reset(num_envs=2)
    with pytest.raises(ValueError, match="use zones"):
        leader.zone(0)


@pytest.mark.slow
def test_cem_on_food_d37_beats_the_paper_trajectories() -> None:
    """Slow: 8 generations x 16 candidates x 2 episodes of 600 steps, then 16 evaluation episodes."""
    config = CrossingConfig(episode_length=600)
    cem = CEMConfig(generations=8, population=16, episodes_per_candidate=2, final_episodes=16, seed=0)
    result = train_feedback_leader(config, zone_seekers, cem, goal=(54, 4), crossed_region=PAPER_CROSSED_REGION)
    assert result.final_score > result.initial_score + 1.0  # seed 0 gives 8.13 -> 11.00
    best_paper = max(  # each trajectory at its own evaluation length (900 / 700 / 600 steps)
        evaluate_leader(leader, zone_seekers, config, 16, leader.length, seed=0)["crossed_mean"]
        for leader in (TrajectoryLeader(preset=name) for name in PAPER_TRAJECTORY_NAMES)
    )
    # seed 0 gives 9.94 crossed in 600 steps; the best preset, T4, about 8.6 in 900
    assert result.final_eval["crossed_mean"] > best_paper


@pytest.mark.slow
def test_drone_leader_learns_with_reinforce_on_food_d37() -> None:
    """Slow: 40 iterations of 16 episodes of 600 steps."""
    config = CrossingConfig(episode_length=600)
    settings = DroneTrainConfig(iterations=40, num_envs=16, final_episodes=16, seed=0)
    result = train_drone_leader(config, zone_seekers, settings, goal=(54, 4), crossed_region=PAPER_CROSSED_REGION)
    first = np.mean([h["score_mean"] for h in result.history[:4]])
    assert result.final_eval["score_mean"] > first + 2.0  # seed 0 gives 4.5 -> 8.9 (crossed 8.3)
