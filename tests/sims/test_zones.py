"""Target-zone schedules: the paper's switching rule, the 8 trajectories, configs and their errors."""

from __future__ import annotations

import pytest

from ctma.config import ConfigError
from ctma.sims.zones import (
    PAPER_TRAJECTORIES,
    PAPER_TRAJECTORY_NAMES,
    STATIC_ZONES,
    NoZone,
    StaticZone,
    WaypointTrajectory,
    ZoneScheduleConfig,
    make_schedule,
    paper_trajectory,
    static_zone,
)

MAP = (60, 20)
Z = (5, 5)


def naive_paper_zones(waypoints, durations, size, n):
    """The switching rule frame by frame, as docs/crossing.md states it (the slow oracle).

    See "The paper's zones and trajectories" there.
    """
    index, out = 0, []
    for f in range(n):
        if (f + 1) % durations[index] == 0 and index < len(waypoints) - 1:
            index += 1
        out.append((waypoints[index], size))
    return out


def test_t8_eval_hand_computed() -> None:
    t8 = paper_trajectory("T8", mode="eval")
    assert t8.length == 600
    for f in range(0, 99):
        assert t8.zone_at(f) == ((15, 0), Z)
    for f in range(99, 199):
        assert t8.zone_at(f) == ((35, 2), Z)
    for f in range(199, 600):
        assert t8.zone_at(f) == ((55, 5), Z)
    assert t8.segments() == [(0, 98, ((15, 0), Z)), (99, 198, ((35, 2), Z)), (199, 599, ((55, 5), Z))]


def test_eval_lengths() -> None:
    lengths = {name: paper_trajectory(name).length for name in PAPER_TRAJECTORY_NAMES}
    assert lengths == {"T1": 900, "T2": 900, "T3": 900, "T4": 900, "T5": 700, "T6": 700, "T7": 700, "T8": 600}


@pytest.mark.parametrize("name", PAPER_TRAJECTORY_NAMES)
def test_eval_dwell_times(name: str) -> None:
    traj = paper_trajectory(name)
    n = len(PAPER_TRAJECTORIES[name])
    dwell = [end - start + 1 for start, end, _ in traj.segments()]
    # 99 for the first, exactly 100 for each middle one, 401 for the last (docs/crossing.md, "The paper's
    # zones and trajectories").
    assert dwell == [99] + [100] * (n - 2) + [401]
    assert traj.segments()[-1][0] == 100 * (n - 1) - 1


def test_train_t7_and_t8() -> None:
    t7 = paper_trajectory("T7", mode="train")
    assert t7.length == 600 and t7.durations == (100, 100, 100, 100)
    last = t7.segments()[-1]
    assert last == (299, 599, ((55, 5), Z)) and last[1] - last[0] + 1 == 301
    t8 = paper_trajectory("T8", mode="train")
    assert t8.length == 500
    assert t8.segments()[-1] == (199, 499, ((55, 5), Z))
    assert paper_trajectory("T7", mode="train", length=300).length == 300
    assert paper_trajectory("T1", mode="train").length == 600


@pytest.mark.parametrize("name", PAPER_TRAJECTORY_NAMES)
@pytest.mark.parametrize("mode", ["eval", "train"])
def test_matches_the_frame_by_frame_rule(name: str, mode: str) -> None:
    traj = paper_trajectory(name, mode=mode)
    expected = naive_paper_zones(traj.waypoints, traj.durations, traj.size, traj.length)
    assert traj.zones() == expected


@pytest.mark.parametrize(
    "durations", [[1, 1, 1], [3, 5, 2], [7, 3, 4], [100, 300, 50, 9], [2, 1, 1, 5], [1, 4, 4]]
)
def test_irregular_durations_match_the_rule(durations: list[int]) -> None:
    waypoints = [(i, 0) for i in range(len(durations))]
    traj = WaypointTrajectory(waypoints, durations, size=(1, 1))
    n = sum(durations) + 50
    assert traj.zones(n) == naive_paper_zones(traj.waypoints, durations, (1, 1), n)


def test_exact_rule() -> None:
    traj = WaypointTrajectory([(0, 0), (5, 0), (10, 0)], [3, 2, 4], size=(1, 1), rule="exact")
    assert [z[0][0] for z in traj.zones()] == [0, 0, 0, 5, 5, 10, 10, 10, 10]
    t8 = paper_trajectory("T8", rule="exact")
    assert t8.segments()[0] == (0, 99, ((15, 0), Z))


def test_zone_at_is_fast_for_large_frames() -> None:
    traj = WaypointTrajectory([(0, 0), (1, 0)], [1, 1], size=(1, 1))
    assert traj.zone_at(10**12) == ((1, 0), (1, 1))
    with pytest.raises(ValueError, match=">= 0"):
        traj.zone_at(-1)


def test_index_and_name_lookup() -> None:
    assert paper_trajectory(0).name == "T1"
    assert paper_trajectory(7).name == "T8"
    assert paper_trajectory("t3").waypoints == PAPER_TRAJECTORIES["T3"]
    with pytest.raises(ConfigError, match="out of range 0..7"):
        paper_trajectory(8)
    with pytest.raises(ConfigError, match="unknown trajectory 'T9'; allowed: T1, T2, T3, T4, T5, T6, T7, T8"):
        paper_trajectory("T9")
    with pytest.raises(ConfigError, match="unknown trajectory mode"):
        paper_trajectory("T1", mode="test")  # type: ignore[arg-type]


def test_static_and_none() -> None:
    assert static_zone("s1").zone_at(0) == ((20, 0), Z)
    assert static_zone("s2").zone_at(123) == ((20, 1), Z)
    assert static_zone("S3").zone == STATIC_ZONES["s3"] == ((20, 2), Z)
    assert NoZone().zone_at(5) is None and NoZone().length is None
    assert StaticZone(((1, 2), (3, 4))).zone_at(7) == ((1, 2), (3, 4))
    with pytest.raises(ConfigError, match="unknown static zone 's4'; allowed: s1, s2, s3"):
        static_zone("s4")


def test_all_paper_zones_fit_food_d37() -> None:
    for name in PAPER_TRAJECTORY_NAMES:
        paper_trajectory(name).validate(*MAP)
    for name in STATIC_ZONES:
        static_zone(name).validate(*MAP)


def test_make_schedule_forms() -> None:
    assert isinstance(make_schedule(None), NoZone)
    assert isinstance(make_schedule("none"), NoZone)
    assert make_schedule("s2").zone_at(0) == ((20, 1), Z)
    assert make_schedule("T8").length == 600
    cfg = ZoneScheduleConfig(kind="trajectory", name="T7", mode="train")
    assert make_schedule(cfg, map_size=MAP).length == 600
    explicit = make_schedule(
        {"kind": "trajectory", "waypoints": [[15, 0], [55, 5]], "name": "mine"}, map_size=MAP
    )
    assert explicit.name == "mine" and explicit.durations == (100, 400) and explicit.length == 500
    explicit_train = make_schedule({"kind": "trajectory", "waypoints": [[15, 0], [55, 5]], "mode": "train"})
    assert explicit_train.durations == (100, 100)
    static = make_schedule({"kind": "static", "zone": [[3, 4], [2, 2]]}, map_size=MAP)
    assert static.zone_at(0) == ((3, 4), (2, 2))
    assert make_schedule({"kind": "static", "name": "s3", "length": 300}).length == 300


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kind": "trajectory", "waypoints": []}, "waypoints must not be empty"),
        ({"kind": "trajectory", "waypoints": [[0, 0]], "durations": [0]}, "durations must be >= 1"),
        ({"kind": "trajectory", "waypoints": [[0, 0]], "durations": [-5]}, "durations must be >= 1"),
        (
            {"kind": "trajectory", "waypoints": [[0, 0], [1, 1]], "durations": [10]},
            "2 waypoints but 1 durations",
        ),
        ({"kind": "trajectory", "name": "T0"}, "one of T1, T2, T3, T4, T5, T6, T7, T8"),
        ({"kind": "trajectory"}, "needs `waypoints` or a preset `name`"),
        ({"kind": "static"}, "needs `zone` or a preset `name` \\(one of s1, s2, s3\\)"),
        ({"kind": "static", "name": "s9"}, "one of s1, s2, s3"),
        ({"kind": "static", "name": "s1", "zone": [[0, 0], [5, 5]]}, "not both"),
        ({"kind": "none", "zone": [[0, 0], [5, 5]]}, "takes no zone"),
        ({"kind": "moving"}, "kind"),
        ({"kind": "trajectory", "name": "T1", "mode": "test"}, "mode"),
        ({"kind": "trajectory", "name": "T1", "size": [0, 5]}, "size must be >= 1"),
        ({"kind": "trajectory", "name": "T1", "speed": 2}, "unknown field"),
    ],
)
def test_bad_configs(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        make_schedule(data)


def test_zones_outside_the_map() -> None:
    with pytest.raises(ConfigError, match=r"waypoint 1 of trajectory 'bad'.*outside the 60x20 map"):
        make_schedule({"kind": "trajectory", "name": "bad", "waypoints": [[0, 0], [56, 5]]}, map_size=MAP)
    with pytest.raises(ConfigError, match="outside the 60x20 map"):
        make_schedule({"kind": "static", "zone": [[20, 16], [5, 5]]}, map_size=MAP)
    with pytest.raises(ConfigError, match="outside the 50x20 map"):
        make_schedule("T1", map_size=(50, 20))
    with pytest.raises(ConfigError, match="outside"):
        make_schedule({"kind": "static", "zone": [[-1, 0], [5, 5]]}, map_size=MAP)


def test_unknown_shorthand() -> None:
    with pytest.raises(ConfigError, match="unknown zone schedule 'T10'; allowed: none, s1, s2, s3, T1"):
        make_schedule("T10")


def test_direct_construction_errors() -> None:
    with pytest.raises(ConfigError, match="at least one waypoint"):
        WaypointTrajectory([], [])
    with pytest.raises(ConfigError, match="positive integers"):
        WaypointTrajectory([(0, 0)], [0])
    with pytest.raises(ConfigError, match="1 waypoints but 2 durations"):
        WaypointTrajectory([(0, 0)], [1, 2])
    with pytest.raises(ConfigError, match="zone size"):
        WaypointTrajectory([(0, 0)], [1], size=(0, 1))
    with pytest.raises(ConfigError, match="episode length"):
        WaypointTrajectory([(0, 0)], [1], length=0)
