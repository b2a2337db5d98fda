"""Issue 26's silent defects: each test fails on the code before its fix (the defect named in its docstring)."""

from __future__ import annotations

import numpy as np
import pytest

from ctma.roles.base import make_role
from ctma.roles.leaders.cem_settings import FeedbackTrainConfig
from ctma.roles.trainable import LeaderLesson
from ctma.roles.world import Problem, SimSpec
from ctma.sims.crossing.config import CrossingConfig
from ctma.sims.crossing.scripted import ZoneSeekingActor
from ctma.sims.zones import ZoneScheduleConfig


def _open_leader_sim(width: int = 16, height: int = 8, length: int = 20) -> SimSpec:
    """A leader sim on an open Crossing field with one apple in the east."""
    rows = ["." * width for _ in range(height)]
    rows[height // 2] = "." * (width - 2) + "O."
    game = CrossingConfig(map="\n".join(rows) + "\n", num_agents=2, episode_length=length)
    goal = (width - 5, height // 2 - 1)
    return SimSpec(kind="leader", name="leader", config=game, episode_length=length, goal=goal,
                   goal_zone=(goal, (3, 3)), zones=ZoneScheduleConfig(kind="none"))


def test_a_learned_feedback_leader_keeps_its_configured_zone_size() -> None:
    """Defect: the feedback leader's learned params reset its configured ``size`` (3x3) to the 5x5 default."""
    sim = _open_leader_sim()
    leader = make_role("leader", "feedback", {"size": [3, 3], "final_dwell": 7})
    settings = FeedbackTrainConfig(generations=1, population=2, episodes_per_candidate=1, final_episodes=1, steps=10)
    lesson = LeaderLesson(sim=sim, followers=lambda n, seed: ZoneSeekingActor(seed=seed),
                          problem=Problem(goal=sim.goal, goal_zone=sim.goal_zone, map_size=(16, 8)), seed=3)
    learned = leader.learn(lesson, settings)  # type: ignore[attr-defined]
    assert tuple(learned.params["size"]) == (3, 3)
    assert learned.params["final_dwell"] == 7
    assert tuple(make_role("leader", "feedback", learned.params).config.size) == (3, 3)
    # A leader configured with nothing learns exactly as before (the demo's `learned` leader).
    default = make_role("leader", "feedback", {}).learn(lesson, settings)  # type: ignore[attr-defined]
    assert tuple(default.params["size"]) == (5, 5)


def test_the_baseline_trains_with_its_configured_culture_and_the_default_dumps_as_before() -> None:
    """Defect: ``BaselineConfig`` had no culture, the baseline always trained as ``pacifist``."""
    from ctma.config import ConfigError, load_config
    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.plan import baseline_train_config

    config = load_config(PipelineConfig, {"baseline": {"culture": {"id": "pacifist_follower"}}})
    assert baseline_train_config(config).culture.id == "pacifist_follower"
    named = load_config(PipelineConfig, {"baseline": {"culture": "warlike"}})  # an id alone
    assert baseline_train_config(named).culture.id == "warlike"
    default = PipelineConfig()
    assert baseline_train_config(default).culture.model_dump() == {"id": "pacifist", "params": {}}
    # A config naming no culture dumps (and so fingerprints) exactly as before the field existed.
    assert set(default.model_dump(mode="json")["baseline"]) == {"episodes", "steps", "t0", "lr"}
    assert PipelineConfig.model_validate(config.model_dump(mode="json")) == config
    with pytest.raises(ConfigError, match=r"baseline\.culture: unknown culture id 'nope'; known cultures: .*pacifist"):
        load_config(PipelineConfig, {"baseline": {"culture": "nope"}})


def test_the_strategists_lesson_carries_the_sims_the_world_model_and_the_games_team_size(tmp_path) -> None:
    """Defect: ``StrategistLesson`` carried no sims, world model or game, and its team was 10 agents
    whatever the game."""
    from ctma.config import ConfigError, load_config
    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.layout import RunLayout
    from ctma.pipeline.plan import planned_lesson
    from ctma.pipeline.steps import strategist_lesson
    from ctma.roles.trainable import StrategistLesson
    from ctma.roles.world import WorldModel

    config = load_config(PipelineConfig, {"game": {"num_agents": 4}})
    layout = RunLayout(tmp_path)
    world = WorldModel([(i, 0) for i in range(4)], source="drone")
    world.record(np.array([[x, y] for x in range(16) for y in range(8)]), np.zeros(128, dtype=np.uint8), 0)
    world.save(layout.world_model)
    sim = _open_leader_sim()
    layout.write_json(layout.sims, [sim.model_dump(mode="json")])
    layout.write_json(layout.leaders, [{"name": "none", "id": "none", "params": {}}])

    lesson = strategist_lesson(config, layout)
    assert lesson.num_agents == 4 and lesson.game == config.game
    assert lesson.sims == [sim] and lesson.world_model == world
    planned = planned_lesson(config)
    assert planned.num_agents == 4 and planned.game == config.game and planned.sims == []
    # No 10-agent default: a lesson names its game (or, without one, its team's size), and the two agree.
    with pytest.raises(ConfigError, match="needs the game"):
        StrategistLesson(leaders=[], followers=[], seed=0, root_seed=0)
    with pytest.raises(ConfigError, match="num_agents=10 but the game has 4 agents"):
        StrategistLesson(leaders=[], followers=[], seed=0, root_seed=0, game=config.game, num_agents=10)
    assert StrategistLesson(leaders=[], followers=[], seed=0, root_seed=0, num_agents=3).num_agents == 3


def test_a_zone_off_a_small_map_names_the_zone_size_and_what_fits() -> None:
    """Defect: a trajectory's 5x5 default size on a 13x5 map failed with ``... is outside the 13x5 map``
    without naming ``size`` or what fits."""
    from ctma.config import ConfigError
    from ctma.sims.zones import ZoneScheduleConfig, make_schedule

    explicit = {"kind": "trajectory", "waypoints": [[10, 1]], "durations": [5]}
    with pytest.raises(ConfigError, match=r"outside the 13x5 map .*`size` \(5, 5\) \(default \(5, 5\), the paper's "
                                          r"zones\) a waypoint \(x, y\) must have x in 0..8 and y in 0..0"):
        make_schedule(explicit, map_size=(13, 5))
    with pytest.raises(ConfigError, match=r"`size` \(6, 6\) is larger than the map: set `size` to at most \(13, 5\)"):
        make_schedule({**explicit, "waypoints": [[0, 0]], "size": [6, 6]}, map_size=(13, 5))
    with pytest.raises(ConfigError, match=r"T1 is the paper's trajectory on its 60x20 map"):
        make_schedule("T1", map_size=(13, 5))
    assert make_schedule({**explicit, "size": [3, 3]}, map_size=(13, 5)).zone_at(0) == ((10, 1), (3, 3))
    assert "default (5, 5)" in str(ZoneScheduleConfig.model_fields["size"].description)
