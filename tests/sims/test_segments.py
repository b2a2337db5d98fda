"""Segment zone schedules (ctma.sims.zones): the paper's schedules as segments, waits read from a step's events,
one-line refusals, and the trajectory leader playing them — its deprecated modes zone for zone as segments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.eval.episodes import play_episodes
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.scripted import ZoneSeekingActor
from ctma.games.crossing.variants import make_variant
from ctma.roles.base import make_role
from ctma.roles.leaders import TrajectoryLeader
from ctma.roles.leaders.trajectory import legacy_segments, segment_params
from ctma.roles.world import Problem
from ctma.sims.protocol import make_vec_sim
from ctma.sims.zones import (
    PAPER_TRAIN_LENGTHS,
    PAPER_TRAJECTORIES,
    PAPER_TRAJECTORY_NAMES,
    WaypointTrajectory,
    eval_durations,
    paper_trajectory,
    resolve_segments,
    segment_schedule,
    train_durations,
)

PAPER = CrossingConfig()
GOAL = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), map_size=(60, 20))


@dataclass
class Events:
    """A step's events as the sim protocol has them: positions (E, N, 2) and who ate (E, N)."""

    position: np.ndarray
    ate: np.ndarray


def events(positions: list[list[tuple[int, int]]], ate: list[list[bool]] | None = None) -> Events:
    where = np.array(positions, dtype=np.int64)
    eaten = np.zeros(where.shape[:2], dtype=bool) if ate is None else np.array(ate, dtype=bool)
    return Events(where, eaten)


def rows_of(schedule, frames: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The zone rows of every frame of a timed schedule or trajectory, as a leader returns them."""
    out = []
    for frame in range(frames):
        zone = schedule.zone_at(frame)
        out.append([0, 0, 0, 0] if zone is None else [*zone[0], *zone[1]])
    return np.array(out, dtype=np.int64)


# ------------------------------------------------------------------------------------------ timed schedules


@pytest.mark.parametrize("rule", ["paper", "exact"])
@pytest.mark.parametrize("mode", ["eval", "train"])
@pytest.mark.parametrize("name", PAPER_TRAJECTORY_NAMES)
def test_a_paper_trajectory_written_as_segments_is_the_paper_schedule(name: str, mode: str, rule: str) -> None:
    corners = PAPER_TRAJECTORIES[name]
    durations = eval_durations(len(corners)) if mode == "eval" else train_durations(len(corners))
    length = PAPER_TRAIN_LENGTHS.get(name, sum(durations)) if mode == "train" else None
    schedule = resolve_segments(
        {
            "segments": [{"at": c, "steps": d} for c, d in zip(corners, durations, strict=True)],
            "rule": rule,
            "length": length,
        }
    )
    paper = paper_trajectory(name, mode=mode, rule=rule)  # type: ignore[arg-type]
    assert schedule.timed and schedule.length == paper.length and schedule.starts == paper.starts
    assert np.array_equal(rows_of(schedule, paper.length), rows_of(paper, paper.length))
    # Played frame by frame in 3 envs, every env shows the same rows.
    player = schedule.player(3)
    played = np.stack([player(frame, None) for frame in range(paper.length)])
    assert np.array_equal(played, np.repeat(rows_of(paper, paper.length)[:, None], 3, axis=1))


@pytest.mark.parametrize("rule", ["paper", "exact"])
def test_random_step_counts_switch_where_the_waypoint_trajectory_switches(rule: str) -> None:
    """Including the paper rule's corner cases: a one-step first waypoint (never shown) and steps that do not
    divide the frames they start at."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(1, 6))
        durations = [int(d) for d in rng.integers(1, 30, size=n)]
        corners = [(int(x), 0) for x in rng.integers(0, 50, size=n)]
        trajectory = WaypointTrajectory(corners, durations, rule=rule)  # type: ignore[arg-type]
        schedule = resolve_segments(
            {"segments": [{"at": c, "steps": d} for c, d in zip(corners, durations, strict=True)], "rule": rule}
        )
        frames = sum(durations) + 10
        player = schedule.player(1)
        played = np.stack([player(frame, None)[0] for frame in range(frames)])
        assert np.array_equal(played, rows_of(trajectory, frames)), durations


def test_until_ends_a_segment_at_a_step_of_the_episode() -> None:
    config = {
        "segments": [{"at": [0, 0], "steps": 10}, {"at": [5, 0], "until": 25}, {"at": [9, 0], "steps": 5}],
        "size": [2, 2],
    }
    exact = resolve_segments({**config, "rule": "exact"})
    assert [exact.index_at(f) for f in (9, 10, 24, 25)] == [0, 1, 1, 2] and exact.length == 30
    # After timed segments an `until` is the steps left (here 15), counted by the rule as any step count is.
    paper = resolve_segments({**config, "rule": "paper"})
    same = WaypointTrajectory([(0, 0), (5, 0), (9, 0)], [10, 15, 5], size=(2, 2), rule="paper")
    assert np.array_equal(rows_of(paper, 40), rows_of(same, 40))
    # A segment of no zone sets the row w = 0.
    lifted = resolve_segments({"segments": [{"at": [0, 0], "steps": 3}, {"at": "none", "steps": 1}], "rule": "exact"})
    assert lifted.zone_at(2) == ((0, 0), (5, 5)) and lifted.zone_at(3) is None
    assert rows_of(lifted, 4)[3].tolist() == [0, 0, 0, 0]


# ------------------------------------------------------------------------------------------------- waits


def test_a_wait_for_followers_inside_ends_each_envs_segment_when_they_are_there() -> None:
    schedule = resolve_segments(
        {
            "segments": [{"at": [0, 0], "wait": {"count": 2}}, {"at": [5, 5], "steps": 3}, {"at": "none", "steps": 1}],
            "size": [2, 2],
            "rule": "exact",
        }
    )
    assert not schedule.timed
    with pytest.raises(ValueError, match="waits for followers"):
        schedule.zone_at(0)
    player = schedule.player(2)
    a, b, none = [0, 0, 2, 2], [5, 5, 2, 2], [0, 0, 0, 0]
    assert player(0, None).tolist() == [a, a]
    # Env 0: two of three followers in the zone (cells x 0..1, y 0..1); env 1: one in it, one out of play.
    step0 = events([[(0, 0), (1, 1), (9, 9)], [(1, 0), (-1, -1), (2, 2)]])
    assert player(1, step0).tolist() == [b, a]
    assert player.index.tolist() == [1, 0] and player.began.tolist() == [1, 0]
    step1 = events([[(5, 5)] * 3, [(1, 0), (0, 1), (2, 2)]])
    assert player(2, step1).tolist() == [b, b]
    # Env 0's second segment holds its 3 steps (frames 1..3), then no zone; env 1's from frame 2.
    assert [player(f, step1).tolist() for f in (3, 4, 5)] == [[b, b], [none, b], [none, none]]
    with pytest.raises(RuntimeError, match="expected frame 6, got 9"):
        player(9, step1)
    assert player(0, None).tolist() == [a, a]  # frame 0 starts the episodes again


def test_a_wait_for_followers_that_ate_counts_each_of_them_once() -> None:
    schedule = resolve_segments(
        {
            "segments": [{"at": [0, 0], "wait": {"event": "ate", "count": 2}}, {"at": [5, 5], "steps": 1}],
            "size": [3, 3],
            "rule": "exact",
        }
    )
    player = schedule.player(1)
    player(0, None)
    inside = [[(1, 1), (2, 2), (8, 8)]]
    assert player(1, events(inside, [[True, False, True]])).tolist() == [[0, 0, 3, 3]]  # agent 2 ate outside
    assert player(2, events(inside, [[True, False, False]])).tolist() == [[0, 0, 3, 3]]  # agent 0 again
    assert player(3, events(inside, [[False, True, False]])).tolist() == [[5, 5, 3, 3]]  # agents 0 and 1


def test_a_wait_counts_its_agents_near_the_zone_after_its_minimum_steps_or_times_out() -> None:
    def advance_frame(wait: dict, steps: int | None = None, frames: int = 12) -> int | None:
        segment = {"at": [4, 4], "wait": wait} if steps is None else {"at": [4, 4], "wait": wait, "steps": steps}
        player = resolve_segments(
            {"segments": [segment, {"at": [0, 0], "steps": 1}], "size": [2, 2], "rule": "exact"}
        ).player(1)
        player(0, None)
        # Agent 0 one cell east of the zone (x 4..5), agent 1 inside, agent 2 far away.
        step = events([[(6, 4), (4, 5), (15, 15)]])
        for frame in range(1, frames):
            if player(frame, step)[0].tolist() == [0, 0, 2, 2]:
                return frame
        return None

    assert advance_frame({"count": 2}) is None  # agent 0 is beside the zone, not in it
    assert advance_frame({"count": 2, "near": 1}) == 1
    assert advance_frame({"fraction": 0.5}) is None  # ceil(0.5 * 3) = 2 followers
    assert advance_frame({"fraction": 0.5, "near": 1}) == 1
    assert advance_frame({"count": 1, "agents": [0, 2]}) is None  # agent 1 is not counted
    assert advance_frame({"count": 1, "agents": [1]}) == 1
    assert advance_frame({"count": 1, "min_steps": 5}) == 5
    assert advance_frame({"count": 3}, steps=7) == 7  # nobody comes: the steps are its timeout


def test_an_until_after_a_wait_is_a_step_of_the_episode_in_each_env() -> None:
    schedule = resolve_segments(
        {
            "segments": [{"at": [0, 0], "wait": {"count": 1}}, {"at": [5, 0], "until": 6}, {"at": [9, 0], "steps": 1}],
            "size": [1, 1],
            "rule": "paper",
        }
    )
    player = schedule.player(2)
    player(0, None)
    here_and_away = events([[(0, 0)], [(3, 3)]])
    indices = []
    for frame in range(1, 9):
        player(frame, here_and_away if frame < 6 else events([[(0, 0)], [(0, 0)]]))
        indices.append(player.index.tolist())
    # Env 0 arrives at once (frame 1) and moves on at step 6; env 1 arrives only at frame 6, so its `until` has
    # passed: it shows that zone one frame (one switch per frame) and moves on at frame 7.
    assert indices == [[1, 0]] * 5 + [[2, 1], [2, 2], [2, 2]]


# ---------------------------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("segments", "message"),
    [
        ([], "at least 1 item"),
        ([{"steps": 3}], "exactly one of `at`"),
        ([{"at": [0, 0], "route": {}, "steps": 3}], "exactly one of `at`"),
        ([{"at": [0, 0]}], "a segment needs an end: `steps`, `until` or `wait`"),
        ([{"at": [0, 0], "steps": 3, "until": 9}], "`steps` or `until`, not both"),
        ([{"route": {}, "until": 9}], "not `until`"),
        ([{"at": [0, 0], "wait": {}}], "exactly one of `count`"),
        ([{"at": [0, 0], "wait": {"count": 3, "agents": [0, 1]}}], "more than the 2 agents counted"),
        ([{"at": [0, 0], "steps": 0}], "greater than or equal to 1"),
        ([{"at": [0, 0], "steps": 3, "size": [0, 2]}], "size must be >= 1"),
    ],
)
def test_a_schedule_that_cannot_be_played_is_refused_naming_the_segment(segments: list, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as error:
        resolve_segments({"segments": segments})
    assert all(len(line) < 200 for line in str(error.value).splitlines())


def test_refusals_that_need_the_map_or_the_steps_before() -> None:
    with pytest.raises(
        ConfigError,
        match=r"the zone of segment 1 of schedule 'segments' \(\(57, 0\), \(5, 5\)\) "
        r"is outside the 60x20 map.*x in 0..55 and y in 0..15",
    ):
        segment_schedule({"segments": [{"at": [0, 0], "steps": 3}, {"at": [57, 0], "steps": 3}]}, (60, 20))
    with pytest.raises(ConfigError, match="segment 1 of schedule 'segments' holds until step 5 but begins at step 10"):
        resolve_segments({"segments": [{"at": [0, 0], "steps": 10}, {"at": [1, 0], "until": 5}]})
    with pytest.raises(ConfigError, match="names the target 'goal', which only a leader on a map resolves"):
        resolve_segments({"segments": [{"at": "goal", "steps": 10}]})
    with pytest.raises(ConfigError, match="waits for 4 followers, but only 3 are counted"):
        resolve_segments({"segments": [{"at": [0, 0], "wait": {"count": 4}}]}, num_agents=3)


# ------------------------------------------------------------------------------------- the trajectory leader


def zone_rows(
    leader: TrajectoryLeader, steps: int, game: CrossingConfig = PAPER, problem: Problem = GOAL, num_envs: int = 2
) -> np.ndarray:
    leader.reset(problem, num_envs=num_envs, seed=0, env_config=game)
    return np.stack([leader.zone_array(frame) for frame in range(steps)])


KEEPERS = {
    "step_cells": 20,
    "dwell": 40,
    "final_dwell": 420,
    "rule": "exact",
    "hold_goal_until": 150,
    "recall_dwell": 20,
}
LEGACY = {
    "goal_park": {"step_cells": 20, "dwell": 40, "final_dwell": 420, "rule": "exact"},
    "goal_call": {"step_cells": 20, "dwell": 40, "final_dwell": 420, "rule": "exact", "hold_goal_until": 300},
    "goal_keepers350": {**KEEPERS, "recall_at": 350},
    "goal_keepers400": {**KEEPERS, "recall_at": 400},
    "recall_at_the_call": {**KEEPERS, "recall_at": 150},
    "recall_paper_rule": {**KEEPERS, "recall_at": 400, "rule": "paper", "dwell": 30},
    "east_then_south": {"shape": "east_then_south", "step_cells": 10, "dwell": 60, "final_dwell": 400},
    "via_and_start": {"via": [[30, 12]], "start": [3, 2], "step_cells": 7, "dwell": 25, "final_dwell": 100},
    "default": {},
    "explicit": {"waypoints": [[10, 0], [30, 5]], "durations": [20, 30], "rule": "paper"},
    **{
        f"{name}_{mode}": {"preset": name, "mode": mode}
        for name in PAPER_TRAJECTORY_NAMES
        for mode in ("eval", "train")
    },
}
"""Every deprecated mode of the trajectory leader: the paper's T1..T8, the moonshot's calls, shapes, waypoints."""

HAND_WRITTEN = {
    "goal_keepers400": [
        {"at": "goal", "steps": 150},
        {"route": {"step_cells": 20, "include_end": False, "blocked": "straight"}, "steps": 40},
        {"at": "goal", "until": 400},
        {"route": {"step_cells": 20, "include_end": False, "blocked": "straight"}, "steps": 20},
        {"at": "goal", "steps": 420},
    ],
    "goal_call": [
        {"at": "goal", "steps": 300},
        {"route": {"step_cells": 20, "include_end": False, "blocked": "straight"}, "steps": 40},
        {"at": "goal", "steps": 420},
    ],
}
"""Segment forms written by hand (not by the converter)."""


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("name", list(LEGACY))
@pytest.mark.parametrize("variant", ["food_d37", "barrier_east"])
def test_every_deprecated_mode_sets_the_zones_of_its_segments(name: str, variant: str) -> None:
    game = make_variant(variant).config()
    legacy = TrajectoryLeader(LEGACY[name])
    steps = (legacy.length or 0) or 700
    former = zone_rows(legacy, steps, game)
    params = segment_params(LEGACY[name])
    assert "segments" in params and not set(params) & {"preset", "hold_goal_until", "recall_at", "waypoints"}
    assert np.array_equal(former, zone_rows(TrajectoryLeader(params), steps, game))
    if name in HAND_WRITTEN:
        written = {"segments": HAND_WRITTEN[name], "rule": "exact"}
        assert np.array_equal(former, zone_rows(TrajectoryLeader(written), steps, game))
    assert len({tuple(r) for r in former[:, 0]}) > 1 and np.array_equal(former[:, 0], former[:, 1])


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_the_zones_set_over_recorded_episodes_are_the_same() -> None:
    """Played in the sim with zone-seeking followers, the former keepers' call and its segments set the same zone
    before every step and the episodes unfold the same (positions of every agent at every step)."""

    def record(leader: TrajectoryLeader) -> tuple[np.ndarray, np.ndarray]:
        game = CrossingConfig(num_agents=4, episode_length=500)
        sim = make_vec_sim(game, 2)
        leader.reset(GOAL, num_envs=2, seed=0, env_config=game)
        zones, positions = [], []

        def watch(step):  # type: ignore[no-untyped-def]
            zones.append(step.zones.copy())
            positions.append(step.result.events.position.copy())

        play_episodes(sim, ZoneSeekingActor(seed=3), 500, zones=leader.zone_array, seed=11, on_step=watch)
        return np.stack(zones), np.stack(positions)

    former = record(TrajectoryLeader(LEGACY["goal_keepers400"]))
    segments = record(TrajectoryLeader({"segments": HAND_WRITTEN["goal_keepers400"], "rule": "exact"}))
    assert np.array_equal(former[0], segments[0]) and np.array_equal(former[1], segments[1])
    assert len({tuple(r) for r in former[0][:, 0]}) == 3  # the goal and the two waypoints before it


def test_the_registered_paper_leaders_are_segments_of_the_paper_trajectories() -> None:
    for name in PAPER_TRAJECTORY_NAMES:
        leader = registry.make("leader", f"paper-{name}")
        assert leader.config.preset is None and len(leader.config.segments) == len(PAPER_TRAJECTORIES[name])
        paper = paper_trajectory(name)
        assert leader.length == paper.length
        assert np.array_equal(zone_rows(leader, paper.length)[:, 0], rows_of(paper, paper.length))
        assert leader.requirements()["paper-trajectories"] == f"its preset {name}"
    with pytest.warns(DeprecationWarning, match="hold_goal_until"):
        TrajectoryLeader(LEGACY["goal_call"])
    assert legacy_segments(TrajectoryLeader(preset="T7", mode="train").config).length == 600


def test_a_leader_that_waits_moves_each_envs_zone_when_its_followers_are_with_it() -> None:
    """Zone-seeking followers on the paper's map: the zone waits at the spawn, then along the route to the goal,
    until 3 of the 4 followers are within a cell of it (else 60 steps). Every advance, read from the recorded
    episodes, happens exactly when the previous step had them there or the patience ran out."""
    game = CrossingConfig(num_agents=4, episode_length=300)
    wait = {"count": 3, "near": 1}
    leader = make_role(
        "leader",
        "trajectory",
        {
            "rule": "exact",
            "segments": [
                {"at": "spawn", "wait": wait, "steps": 60},
                {"route": {"to": "goal", "step_cells": 6, "include_end": False}, "wait": wait, "steps": 60},
                {"at": "goal", "steps": 100},
            ],
        },
    )
    assert leader.closed_loop
    sim = make_vec_sim(game, 3)
    leader.reset(GOAL, num_envs=3, seed=0, env_config=game)
    recorded: list = []

    def watch(step):  # type: ignore[no-untyped-def]
        recorded.append((step.zones.copy(), step.result.events.position.copy()))

    play_episodes(sim, ZoneSeekingActor(seed=0), 300, zones=leader.zone_array, seed=5, on_step=watch)
    zones = np.stack([z for z, _ in recorded])  # (T, E, 4): the zone during each step
    positions = np.stack([p for _, p in recorded])
    advances = 0
    for env in range(3):
        held = 0
        for frame in range(1, 300):
            held += 1
            x0, y0, w, h = zones[frame - 1, env]
            x, y = positions[frame - 1, env, :, 0], positions[frame - 1, env, :, 1]
            near = (x >= x0 - 1) & (x <= x0 + w) & (y >= y0 - 1) & (y <= y0 + h) & (x >= 0)
            moved = not np.array_equal(zones[frame, env], zones[frame - 1, env])
            at_goal = tuple(zones[frame - 1, env, :2]) == (54, 4)
            if not at_goal:
                assert moved == (near.sum() >= 3 or held >= 60), (env, frame)
            if moved:
                held, advances = 0, advances + 1
    assert advances > 3 and tuple(zones[-1, 0, :2]) == (54, 4)  # it led the team to the goal
    with pytest.raises(RuntimeError, match="closed-loop"):
        leader.zone_array(7)


def test_a_leader_refuses_a_schedule_its_map_cannot_hold_in_one_line() -> None:
    rows = make_variant("barrier_east").map_text.splitlines()
    closed = CrossingConfig(map="\n".join(row[:30] + "#" + row[31:] for row in rows))  # the barrier's gap shut
    blocked = TrajectoryLeader(segments=[{"route": {"to": "goal"}, "steps": 10}, {"at": "goal", "steps": 10}])
    with pytest.raises(ConfigError, match=r"no path for the zone from \(2, 0\) to \(54, 4\) on the 60x20 map") as error:
        blocked.reset(GOAL, env_config=closed)
    assert "\n" not in str(error.value) and "blocked: straight" in str(error.value)
    straight = TrajectoryLeader(
        segments=[{"route": {"to": "goal", "blocked": "straight"}, "steps": 10}, {"at": "goal", "steps": 10}]
    )
    straight.reset(GOAL, env_config=closed)
    assert straight.zone(straight.length - 1) == ((54, 4), (5, 5))  # over the wall to the goal
    off = TrajectoryLeader(segments=[{"at": [58, 0], "steps": 10}])
    with pytest.raises(ConfigError, match="outside the 60x20 map"):
        off.reset(GOAL, env_config=PAPER)
    with pytest.raises(ConfigError, match="unknown zone target 'home'; known: goal, spawn, pile"):
        TrajectoryLeader(segments=[{"at": "home", "steps": 3}], targets={"pile": [20, 3]}).reset(GOAL, env_config=PAPER)
    with pytest.raises(ConfigError, match="give `segments` or the deprecated fields"):
        TrajectoryLeader(segments=[{"at": [0, 0], "steps": 3}], hold_goal_until=10)
    with pytest.raises(ConfigError, match="waits for 12 followers, but only 10 are counted"):
        TrajectoryLeader(segments=[{"at": "spawn", "wait": {"count": 12}}]).reset(GOAL, env_config=PAPER)


def test_the_pipeline_refuses_a_leader_whose_schedule_the_game_cannot_hold_before_step_1() -> None:
    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig
    from ctma.pipeline.plan import check_roles

    def check(params: str) -> None:
        leaders = f"leaders=[{{id: none}}, {{id: trajectory, name: bad, params: {params}}}]"
        check_roles(load_config(PipelineConfig, demo_config_path(), [leaders]))

    with pytest.raises(ConfigError, match=r"^leaders.1: leader 'bad': the zone of segment 1 .* is outside the 60x20"):
        check("{segments: [{at: spawn, steps: 3}, {at: [70, 0], steps: 3}]}")
    with pytest.raises(ConfigError, match="^leaders.1: leader 'bad': unknown zone target 'home'"):
        check("{segments: [{at: goal, steps: 3}, {at: home, steps: 4}]}")
    with pytest.raises(ConfigError, match="segment 0 of schedule 'segments' waits for 11 followers, but only 10"):
        check("{segments: [{at: spawn, wait: {count: 11}}]}")
    with pytest.raises(ConfigError, match="segment 1 of schedule 'segments' holds until step 20 but begins at step 30"):
        check("{segments: [{at: goal, steps: 30}, {at: spawn, until: 20}]}")  # the goal is not needed for that
    check("{segments: [{route: {to: goal}, steps: 30}, {at: goal, steps: 20}]}")  # the goal comes at step 3
    # With its own goal, a route the walls cut off is refused on the game's map before anything is played.
    rows = make_variant("barrier_east").map_text.splitlines()
    closed = CrossingConfig(map="\n".join(row[:30] + "#" + row[31:] for row in rows))
    leader = TrajectoryLeader(goal=(54, 4), segments=[{"route": {"to": "goal"}, "steps": 10}])
    with pytest.raises(ConfigError, match="no path for the zone from"):
        leader.check_game(closed)
    leader.check_game(PAPER)
    TrajectoryLeader(segments=[{"route": {"to": "goal"}, "steps": 10}]).check_game(closed)  # checked at reset


def test_the_schedule_of_docs_pipeline_md_plays_as_it_says() -> None:
    """docs/pipeline.md's example leader: it waits on the goal 150 steps, leads from the spawn, and holds the goal
    until 6 followers have eaten there (here none is perceived, so until step 400), then leads once more."""
    from pathlib import Path

    import yaml

    page = (Path(__file__).resolve().parents[2] / "docs" / "pipeline.md").read_text()
    block = page[page.index("## Leaders' zone schedules") :].split("```yaml")[1].split("```")[0]
    params = yaml.safe_load(block)["leaders"][0]["params"]
    leader = make_role("leader", "trajectory", params)
    assert leader.closed_loop
    rows = zone_rows(leader, 500)[:, 0]
    goal = [54, 4, 5, 5]
    assert rows[0].tolist() == rows[149].tolist() == goal and rows[150].tolist() != goal
    waiting = [f for f in range(150, 500) if rows[f].tolist() == goal]
    assert waiting[0] < 400 and rows[399].tolist() == goal and rows[400].tolist() != goal
