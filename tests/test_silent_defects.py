"""Issue 26's silent defects: each test fails on the code before its fix (the defect named in its docstring)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from ctma.config import StrictModel
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.scripted import ZoneSeekingActor
from ctma.roles.base import make_role
from ctma.roles.leaders.cem_settings import FeedbackTrainConfig
from ctma.roles.trainable import LeaderLesson
from ctma.roles.world import Problem, SimSpec, WorldModel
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


# ------------------------------------------------------------------------------------------------- the report

DEMO = Path(__file__).resolve().parents[1] / "docs" / "results" / "demo"


def _leader_row(crossed: tuple[float, float], apples: tuple[float, float], first: float,
                training: dict | None = None) -> dict:
    return {"crossed_mean": crossed[0], "crossed_ci": crossed[1], "apples_per_agent_mean": apples[0],
            "apples_per_agent_ci": apples[1], "first_crossing_mean": first, "majority_crossing_mean": None,
            "episodes": 4, "steps": 500, "score_mean": 0.0, "score_ci": None, "episodes_with_crossing": 1,
            "with_zone_mean": 0.0, "training": training}


def _demo_report(config, **changes):  # type: ignore[no-untyped-def]
    """The demo's report rendered from its committed results (docs/results/demo: eval.json, summary.json) and
    the step results its report.md shows; ``changes`` replace parts (scout, leaders, strategist)."""
    from ctma.pipeline.results import LeadersResult, ScoutResult, StrategistResult
    from ctma.report import PipelineReport, pipeline_report

    summary = json.loads((DEMO / "summary.json").read_text())
    cem = {"method": "CEM ranked by (success, food)", "initial_score": 4.3125, "final_score": 5.375, "generations": 5,
           "history": [{"generation": g, "success_mean": 0.0, "food_mean": 0.0} for g in range(5)]}
    parts = {
        "scout": ScoutResult(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, window=(5, 5),
                             apples_seen=16, cells_known=1441,
                             sims=[{"name": n, "kind": "follower_static", "episode_length": 300} for n in
                                   ("follower_static_1", "follower_static_2", "follower_static_3",
                                    "follower_trajectory_3", "leader")]),
        "leaders": LeadersResult(sim="leader", follower="zone_follower", leaders={
            "none": _leader_row((4.0, 2.91), (13.2, 4.0), 81.0),
            "straight": _leader_row((4.75, 1.52), (11.78, 1.36), 95.25),
            "T8": _leader_row((4.75, 1.52), (10.12, 1.95), 151.25),
            "learned": _leader_row((4.5, 1.59), (14.12, 4.57), 127.0, cem),
        }),
        "strategist": StrategistResult(choice={"leader": "T8", "follower": "zone_follower"}, trained=True,
                                       held_out_ratio=summary["held_out_ratio"],
                                       master_policy_ratio=0.7217391304347827),
    }
    parts.update(changes)
    return pipeline_report(PipelineReport(
        config=config, rows=json.loads((DEMO / "eval.json").read_text()), team=summary["team"],
        curves=Path("curves.png"), gif=Path("team.gif"), **parts))


def test_the_demos_report_renders_byte_identical_from_its_committed_results() -> None:
    """The words the report now derives from the config (team size, window, strategist, baseline culture,
    learner's unit) are the demo's own: its committed report.md, byte for byte."""
    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.plan import make_plan

    config = load_config(PipelineConfig, demo_config_path())
    objective = make_plan(config).strategist.scored_by("crossed")  # type: ignore[union-attr]
    report = _demo_report(config, objective=objective, master_policy_pick="T8+zone_follower")
    assert report == (DEMO / "report.md").read_text()


def test_the_report_prints_the_games_own_team_size_window_strategist_baseline_and_learner_unit() -> None:
    """Defect: reports printed "(of 10)", "5×5 window", "the master policy picks" and "generations" (for a
    REINFORCE learner) whatever the game, strategist and learner."""
    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.results import LeadersResult, ScoutResult, StrategistResult

    config = load_config(PipelineConfig, demo_config_path(), [
        "game.num_agents=4", "strategist={id: rehearsal, name: rehearse}", "baseline.culture=warlike"])
    reinforce = {"method": "REINFORCE", "initial_score": 1.0, "final_score": 2.0, "generations": 10,
                 "history": [{"iteration": i, "score_mean": 0.0, "crossed_mean": 0.0} for i in range(10)]}
    report = _demo_report(
        config,
        scout=ScoutResult(goal=(3, 1), goal_zone=((3, 1), (3, 3)), food_in_goal=2, window=(3, 3), apples_seen=2,
                          cells_known=40, sims=[]),
        leaders=LeadersResult(sim="leader", follower="f", leaders={
            "drone": _leader_row((1.0, 0.5), (2.0, 0.5), 9.0, reinforce)}),
        strategist=StrategistResult(choice={"leader": "drone", "follower": "f"}, trained=True),
    )
    assert "(of 4)" in report and "(of 10)" not in report
    assert "2 apples in its 3×3 window" in report and "5×5" not in report
    assert "On the actual game the strategist `rehearse` picks leader `drone`" in report
    assert "master policy" not in report and "It was not scored on held-out variants" in report
    assert "learned by REINFORCE over 10 iterations" in report and "generations" not in report
    assert "The temperature baseline is a team of culture `warlike` trained" in report


# ------------------------------------------------------------------------------------------- the world model


class _Field:
    """A protocol map (MapLike: width, height, walls, apples) and nothing more: no ``inside``."""

    def __init__(self, text: str) -> None:
        rows = text.strip("\n").splitlines()
        chars = np.array([list(r) for r in rows]).T  # [x, y]
        self.width, self.height = chars.shape
        self.walls, self.apples = chars == "#", chars == "G"


class _RingedGame(StrictModel):
    """A test-defined game whose 13x5 map holds its own border walls (no ring outside it), with gem sims."""

    vec_sim_id: ClassVar[str] = "test-ringed-v0"
    sim_kinds: ClassVar[dict[str, list[str]]] = {"gem_practice": ["static"]}

    map: str = "#############\n#...........#\n#.........G.#\n#...........#\n#############\n"
    num_agents: int = 2
    episode_length: int = 20

    @property
    def grid(self) -> _Field:
        return _Field(self.map)

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(1, 1), (2, 1)]


GEM, BLOCK = 1, 2  # the test game's observation bits


def _perceive_all(world: WorldModel, game: _RingedGame) -> None:
    """What a scout of the test game sees: every map cell, in the game's own bits (nothing beyond the edge)."""
    grid = game.grid
    cells = np.array([[x, y] for x in range(grid.width) for y in range(grid.height)])
    x, y = cells[:, 0], cells[:, 1]
    bits = np.where(grid.walls[x, y], BLOCK, 0) | np.where(grid.apples[x, y], GEM, 0)
    world.record(cells, bits, 0)


def test_a_world_model_of_a_game_has_the_maps_own_extent_and_reads_the_games_bits() -> None:
    """Defect: the world model knew only the Crossing's cell bits and its wall ring: it measured a 13x5 map
    (its border walls on the map) as 12x4."""
    from ctma.roles.world import CellBits

    game = _RingedGame()
    world = WorldModel.for_game(game, source="test", bits=CellBits(food=GEM, wall=BLOCK, river=0))
    _perceive_all(world, game)
    assert world.extent() == world.size == (13, 5)
    assert world.apples() == [(10, 2)] and (0, 0) in world.walls() and (12, 4) in world.walls()
    back = WorldModel.from_dict(json.loads(json.dumps(world.to_dict())))
    assert back == world and back.extent() == (13, 5) and back.bits == world.bits
    # Measured the Crossing's way (a model without the game's size), the same perception is 12x4.
    measured = WorldModel(game.spawns, bits=world.bits)
    _perceive_all(measured, game)
    assert measured.extent() == (12, 4)
    # The Crossing's saved models keep their format: no new keys unless set.
    assert set(WorldModel([(0, 0)]).to_dict()) == {"format", "source", "frames", "spawn", "origin", "shape", "layers"}
    with pytest.raises(ValueError, match=r"map_size must be two ints >= 1"):
        WorldModel([(0, 0)], map_size=(0, 5))


def test_problem_and_sim_kinds_are_open_to_a_games_own() -> None:
    """Defect: ``Problem.kind`` allowed only ``reach_richest_food`` and ``SimSpec.kind`` the Crossing's four
    kinds; ``SimSpec`` also called ``grid.inside()``, which the protocol's map does not declare."""
    from ctma.roles.world import problem_kinds, register_problem_kind, register_sim_kind, sim_kinds_of

    game = _RingedGame()
    zone = ((9, 1), (3, 3))
    # A kind the game declares (its config's `sim_kinds`), with the schedules it takes; the goal checked on the
    # protocol's map (width, height) alone.
    spec = SimSpec(kind="gem_practice", name="practice", config=game, episode_length=20, goal=(10, 2),
                   goal_zone=zone, zones=ZoneScheduleConfig(kind="static", zone=zone))
    assert spec.kind == "gem_practice" and "gem_practice" in sim_kinds_of(game)
    with pytest.raises(ValueError, match=r"a gem_practice sim needs a 'static' zone schedule"):
        SimSpec(kind="gem_practice", name="p", config=game, episode_length=20, zones=ZoneScheduleConfig(kind="none"))
    with pytest.raises(ValueError, match=r"goal \(13, 2\) is off the 13x5 map"):
        SimSpec(kind="leader", name="l", config=game, episode_length=20, goal=(13, 2))
    with pytest.raises(ValueError, match=r"unknown sim kind 'gem_race' for game 'test-ringed-v0'; known: .*"
                                         r"gem_practice.*register_sim_kind"):
        SimSpec(kind="gem_race", name="r", config=game, episode_length=20)
    # A registered kind, for any game; the Crossing's built-in kinds are registered ones.
    register_sim_kind("test_gem_race", schedules=["none", "trajectory"], override=True)
    assert SimSpec(kind="test_gem_race", name="r", config=game, episode_length=20).kind == "test_gem_race"
    assert SimSpec(kind="test_gem_race", name="r", config=CrossingConfig(), episode_length=500).kind == "test_gem_race"
    with pytest.raises(ValueError, match="unknown sim kind 'gem_practice'"):  # declared by the test game only
        SimSpec(kind="gem_practice", name="p", config=CrossingConfig(), episode_length=500,
                zones=ZoneScheduleConfig(kind="static", zone=zone))
    # Problem kinds: the paper's is registered; a game registers its own.
    assert "reach_richest_food" in problem_kinds()
    with pytest.raises(ValueError, match=r"unknown problem kind 'collect_gems'; registered: .*reach_richest_food"):
        Problem(kind="collect_gems")
    register_problem_kind("collect_gems", "gather at a gem", override=True)
    assert Problem(kind="collect_gems", goal=(10, 2)).kind == "collect_gems"


# ------------------------------------------------------------------------------------------------ the baseline


def _baseline_files(run: Path) -> dict[str, tuple[int, int]]:
    """Each file of the baseline's run: (inode, mtime) — changed when it is trained again."""
    return {str(p.relative_to(run)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in sorted(run.rglob("*")) if p.is_file() and not p.name.startswith(".ctma.lock")}


def test_rerunning_step_5_keeps_an_unchanged_baseline_and_retrains_a_changed_or_damaged_one(tmp_path: Path) -> None:
    """Defect: re-running step 5 (asked, or after its config changed) trained the temperature baseline again
    although its config was unchanged and its run verified."""
    from test_pipeline import Recorder, tiny_config

    from ctma.pipeline import Pipeline

    path = tmp_path / "run"
    Pipeline(tiny_config(), path).run()
    run = path / "steps" / "5_evaluate" / "baseline"
    trained = _baseline_files(run)
    assert any(name.endswith(".safetensors") for name in trained)

    # Asked to rerun step 5: the baseline is kept, the evaluation runs again.
    recorder = Recorder()
    Pipeline(tiny_config(), path, callbacks=[recorder]).run(rerun="evaluate")
    assert _baseline_files(run) == trained
    assert any("keeping baseline" in m for m in recorder.messages)
    assert any("reusing the temperature baseline" in m for m in recorder.messages)
    assert Pipeline(tiny_config(), path).is_finished("evaluate")

    # Step 5's own config changed, the baseline's did not: kept.
    changed = tiny_config("evaluation={episodes: 3, steps: 100, gif: false}")
    recorder = Recorder()
    results = Pipeline(changed, path, callbacks=[recorder]).run()
    assert _baseline_files(run) == trained and results["evaluate"].baseline_crossed is not None
    assert any("keeping baseline" in m for m in recorder.messages)

    # A baseline file changed since the step recorded it: trained again.
    checkpoint = next(p for p in sorted(run.rglob("*.safetensors")))
    checkpoint.write_bytes(checkpoint.read_bytes() + b"\0")
    recorder = Recorder()
    Pipeline(changed, path, callbacks=[recorder]).run(rerun="evaluate")
    assert not any("keeping baseline" in m for m in recorder.messages)
    assert any("training the temperature baseline" in m for m in recorder.messages)
    again = _baseline_files(run)

    # The baseline's own config changed: trained again.
    recorder = Recorder()
    Pipeline(tiny_config("baseline={episodes: 2, steps: 20, t0: 2.0}"), path, callbacks=[recorder]).run()
    assert not any("keeping baseline" in m for m in recorder.messages)
    assert _baseline_files(run) != again
