"""The examples: the extension example runs and its plugins behave, the training YAMLs equal the presets, and
every code block of docs/extending.md from "A new game" on is an excerpt of an example file or is run here."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import yaml
from support.registry_tables import copy_registry_tables

import ctma
from ctma import registry
from ctma.config import ConfigError, load_config
from ctma.cultures import make_culture
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.paper.presets import preset
from ctma.games.crossing.types import CrossingEvents
from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.rollout import collect_rollout
from ctma.pipeline import Pipeline, PipelineConfig
from ctma.roles.world import Problem
from ctma.seeding import numpy_rng
from ctma.testing import check_culture, check_role, check_sim
from ctma.training.config import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SCRIPT = EXAMPLES / "extend_custom_game.py"
DOCS = ROOT / "docs" / "extending.md"

TINY_COMMAND = "python examples/extend_custom_game.py --tiny"
"""The command docs/extending.md shows (``test_the_example_runs_the_pipeline_at_a_tiny_budget`` runs it)."""

FOOD_D37_PROBLEM = Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), food_in_goal=13, map_size=(60, 20))


def load_module(path: Path, name: str) -> ModuleType:
    """Import a Python file as a fresh module."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def example(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """The example module, imported into copies of the registry's tables so that its plugins vanish after."""
    copy_registry_tables(monkeypatch, ("sim", "culture", "leader"))
    return load_module(SCRIPT, "extend_custom_game")


def events(position: list, fired: list | None = None, in_zone: list | None = None) -> CrossingEvents:
    """Events of the given positions ((E, N, 2) or (N, 2)); everything else false."""
    where = np.asarray(position, dtype=np.int64)
    shape = where.shape[:-1]
    flags = {name: np.zeros(shape, dtype=bool) for name in ("ate", "tagged", "in_banned_zone")}
    counts = {name: np.zeros(shape, dtype=np.int64) for name in ("us_hits", "them_hits", "orientation")}
    return CrossingEvents(
        fired=np.asarray(fired if fired is not None else np.zeros(shape), dtype=bool),
        in_target_zone=np.asarray(in_zone if in_zone is not None else np.zeros(shape), dtype=bool),
        position=where,
        **flags,
        **counts,
    )


# ------------------------------------------------------------------------------------------ the script


def test_the_example_runs_the_pipeline_at_a_tiny_budget(tmp_path: Path) -> None:
    out = tmp_path / "walled"
    env = {**os.environ, "CTMA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    command = [sys.executable, *TINY_COMMAND.split()[1:], "--out", str(out)]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "my-walled-crossing-v0: 60x20, 10 agents, a wall at x=36 open in rows 14..16" in done.stdout
    assert "report:" in done.stdout

    stored = yaml.safe_load((out / "config.yaml").read_text())
    assert stored["game"]["map"] == (EXAMPLES / "maps" / "walled_crossing.txt").read_text()
    assert stored["followers"][0]["params"]["culture"]["id"] == "pacifist_explorer"
    steps = out / "steps"
    assert json.loads((steps / "1_scout" / "result.json").read_text())["goal"] == [54, 4]
    leaders = json.loads((steps / "3_leaders" / "leaders.json").read_text())
    assert [c["id"] for c in leaders] == ["none", "goal-straight", "doorway", "feedback"]
    rows = json.loads((steps / "5_evaluate" / "eval.json").read_text())
    assert any("doorway+explorers" in name for name in rows)  # a fixed pair or the chosen team
    assert all(0.0 <= row["crossed_mean"] <= 10.0 for row in rows.values())
    assert (steps / "5_evaluate" / "report.md").is_file() and (steps / "5_evaluate" / "team.gif").is_file()


def test_the_example_config_validates(example: ModuleType, tmp_path: Path) -> None:
    config = example.load_pipeline_config()
    assert isinstance(config, PipelineConfig)
    assert config.game.map == example.MAP_PATH.read_text()
    assert [s.label for s in config.leaders] == ["none", "straight", "doorway", "learned"]
    Pipeline(config, tmp_path / "run")  # every role id and role param is known
    assert not (tmp_path / "run").exists()


def test_main_reports_bad_input_in_one_line(example: ModuleType, capsys: pytest.CaptureFixture) -> None:
    assert example.main(["--set", "leaders.2.id=no-such-leader"]) == 2
    error = capsys.readouterr().err
    assert error.startswith("extend_custom_game: error: unknown leader id 'no-such-leader'")
    assert len(error.strip().splitlines()) == 1


# ------------------------------------------------------------------------------------------ the plugins


def test_the_walled_map_and_its_sim(example: ModuleType) -> None:
    grid = example.load_walled_map()
    assert example.find_doorway(grid.walls) == (36, 14, 16)
    assert example.find_doorway(CrossingConfig().grid.walls) is None
    with pytest.raises(ConfigError, match="no wall across it"):
        example.load_walled_map(ROOT / "ctma" / "games" / "crossing" / "maps" / "food_d37.txt")
    env = ctma.make(example.SIM_ID, max_cycles=5)
    assert env.config.grid.to_text() == grid.to_text() and env.max_cycles == 5
    # The sim conformance check ctma ships for plugin authors, on the example's sim.
    check_sim(example.SIM_ID)


def test_pacifist_explorer_rewards_first_visits_per_episode(example: ModuleType) -> None:
    culture = make_culture("pacifist_explorer", visit_bonus=0.5)
    start = [[(0, 0), (1, 0)], [(0, 0), (-1, -1)]]  # env 1's agent 1 is tagged out: no cell
    rewards = np.zeros((2, 2), dtype=np.float32)
    first = culture(events(start, fired=[[1, 0], [0, 0]]), rewards)
    np.testing.assert_array_equal(first, [[-0.5, 0.5], [0.5, 0]])
    np.testing.assert_array_equal(culture(events(start), rewards), [[0, 0], [0, 0]])  # visited already
    moved = [[(30, 15), (1, 0)], [(0, 0), (2, 3)]]  # beyond the cells seen so far: the memory grows
    np.testing.assert_array_equal(culture(events(moved), rewards), [[0.5, 0], [0, 0.5]])
    np.testing.assert_array_equal(culture(events(start), rewards), [[0, 0], [0, 0]])  # same episode
    culture.reset()  # new episodes start
    np.testing.assert_array_equal(culture(events(start), rewards), [[0.5, 0.5], [0.5, 0]])

    single = make_culture("pacifist_explorer", target_reward=5.0)
    out = single(events([(3, 4), (3, 4)], in_zone=[1, 0]), np.zeros(2, dtype=np.float32))
    assert out.dtype == np.float32 and out.shape == (2,)
    np.testing.assert_allclose(out, [5.1, 0.1])
    with pytest.raises(ConfigError, match="its parameters: laser_penalty, visit_bonus, target_reward"):
        make_culture("pacifist_explorer", bonus=1.0)
    # The culture conformance check ctma ships: a stateful culture passes when reset() forgets its state.
    check_culture("pacifist_explorer")


def test_the_training_rollout_resets_the_explorer_every_episode(example: ModuleType) -> None:
    """Each rollout starts new episodes: the spawn cells earn the first-visit bonus again in every one."""
    culture = make_culture("pacifist_explorer", laser_penalty=0.0, visit_bonus=1.0)
    env = CrossingVecEnv(1, episode_length=3)
    policy = BatchedTeamPolicy(env.num_agents, seeds=[0])
    for episode in range(2):
        rollout = collect_rollout(env, policy, [1.0], [numpy_rng(episode, "actions")], 3, culture=culture)
        np.testing.assert_array_equal(rollout.culture_rewards[0], np.ones((1, env.num_agents)))


def test_doorway_leader_waits_in_front_of_the_opening(example: ModuleType) -> None:
    walled = CrossingConfig(map=example.MAP_PATH.read_text())
    params = {"step_cells": 10, "dwell": 60, "door_dwell": 120, "final_dwell": 400}
    leader = registry.make("leader", "doorway", **params)
    leader.reset(FOOD_D37_PROBLEM, env_config=walled)
    waypoints, durations = list(leader.trajectory.waypoints), list(leader.trajectory.durations)
    wait = durations.index(120)
    (bx, by), (ax, _) = waypoints[wait], waypoints[wait + 1]
    assert bx + 4 < 36 < ax  # the zone waits west of the wall, then moves east of it
    assert by <= 14 and by + 4 >= 16  # ... covering the opening's rows
    assert waypoints[-1] == (54, 4) and durations[-1] == 400
    walls = walled.grid.walls
    assert not any(walls[x + 2, y + 2] for x, y in waypoints)  # no waypoint centres the zone on a wall

    # Without a wall across the map it is the goal-straight leader.
    plain = registry.make("leader", "doorway", **params)
    straight = registry.make("leader", "goal-straight", step_cells=10, dwell=60, final_dwell=400)
    plain.reset(FOOD_D37_PROBLEM, env_config=CrossingConfig())
    straight.reset(FOOD_D37_PROBLEM, env_config=CrossingConfig())
    assert plain.trajectory.waypoints == straight.trajectory.waypoints

    # The role conformance check ctma ships for plugin authors, on the example's leader.
    check_role("leader", "doorway")


# ------------------------------------------------------------------------------------------ YAML examples


@pytest.mark.parametrize(
    ("filename", "preset_name"),
    [("paper_baseline.yaml", "baseline_t1.0_300"), ("traj_T8.yaml", "traj_T8_t1.5")],
)
def test_training_examples_equal_the_presets(filename: str, preset_name: str) -> None:
    assert load_config(TrainConfig, EXAMPLES / filename) == preset(preset_name)


def test_the_documented_culture_and_zone_swap() -> None:
    swap = ["culture={id: pacifist}", "zones={kind: none}"]
    config = load_config(TrainConfig, EXAMPLES / "traj_T8.yaml", swap)
    assert make_culture(config.culture).params() == {"laser_penalty": -1.0}
    assert config.evaluation_protocol().kind == "followers"  # the file names the follower protocol
    with pytest.raises(ConfigError, match="has no parameter 'target_reward'"):
        make_culture(load_config(TrainConfig, EXAMPLES / "traj_T8.yaml", ["culture.id=pacifist"]).culture)


# ------------------------------------------------------------------------------------------ the docs


def test_every_extending_code_block_is_an_example_excerpt_or_is_run() -> None:
    """From "A new game" on, each block is part of an example file, or (bash) a command run by these tests."""
    text = DOCS.read_text().split("## A new game", 1)[1]
    blocks = re.findall(r"```(\w+)\n(.*?)```", text, re.S)
    assert len(blocks) >= 6
    sources = [p.read_text() for p in sorted(EXAMPLES.rglob("*")) if p.suffix in (".py", ".yaml", ".txt")]
    for language, body in blocks:
        if language == "bash":
            assert body.strip().splitlines() in ([TINY_COMMAND], [SECOND_TINY_COMMAND]), body
        else:
            assert any(body in source for source in sources), f"not an excerpt of examples/:\n{body}"


def test_cli_runs_the_example_yaml_with_the_example_as_a_plugin(tmp_path: Path) -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "walled"
    command = [
        sys.executable,
        "-m",
        "ctma.cli",
        "--plugin",
        str(root / "examples" / "extend_custom_game.py"),
        "run",
        str(root / "examples" / "walled_crossing.yaml"),
        "--stop-after",
        "scout",
        "--out",
        str(out),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # The map path in the YAML is relative to the YAML file, not to the working directory.
    assert (out / "steps" / "1_scout" / "world_model.json").is_file()
    missing = subprocess.run(
        [sys.executable, "-m", "ctma.cli", "--plugin", "nope_plugin.py", "presets"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert missing.returncode == 2 and "plugin file 'nope_plugin.py' does not exist" in missing.stderr


# ------------------------------------------------------------------------------------------ the second game

SECOND_TINY_COMMAND = "python examples/second_game.py --tiny"
"""The command docs/extending.md shows for the second game (the end-to-end test below runs it)."""


def test_gathering_is_a_sim_of_the_protocol_with_its_own_rules(gathering: ModuleType) -> None:
    from ctma.sims.protocol import VecSim, make_vec_sim

    field = "\n".join(["......", "..G...", "......", "##....", "......"]) + "\n"
    config = gathering.GatheringConfig(
        map=field, num_agents=2, spawn_points=[(0, 0), (5, 0)], quorum=2, regrowth=3, view=5, episode_length=20
    )
    sim = make_vec_sim(config, 2)
    assert isinstance(sim, gathering.GatheringVecEnv) and isinstance(sim, VecSim)
    obs = sim.reset(packed=True)
    assert obs.shape == (2, 2, 5, 5) and obs.dtype == np.uint8
    # The window is north-up and centred on the agent: beyond the map's edge reads as wall.
    assert (obs[0, 0, :2, :] & gathering.BLOCK).all() and (obs[0, 0, :, :2] & gathering.BLOCK).all()
    assert obs[0, 0, 2, 2] & gathering.AGENT and obs[0, 0, 4, 3] & gathering.GEM  # itself; the gem at (2, 1)

    def play(moves: list[tuple[int, int]]) -> list:
        return [sim.step(np.array([list(m)] * 2)) for m in moves]

    south, east, west, stay = 2, 1, 3, 4
    # Agent 0 alone beside the gem: a heavy gem is not collected by one.
    (step,) = play([(east, stay)])
    assert step.rewards.sum() == 0 and not step.events.ate.any()
    # Agent 1 walks west until it stands within one cell of the gem too: both collect it, +1 each.
    steps = play([(stay, west), (stay, west)])
    assert steps[0].rewards.sum() == 0
    assert steps[1].rewards.tolist() == [[1.0, 1.0]] * 2 and steps[1].events.helpers.tolist() == [[2, 2]] * 2
    assert steps[1].events.ate.all() and not steps[1].events.fired.any()
    # It is gone for `regrowth` steps, then collected again by the pair still standing there.
    later = play([(stay, stay)] * 3)
    assert [s.rewards.sum() for s in later] == [0.0, 0.0, 4.0]
    # Walls block: agent 0 at (1, 0) walks south twice; (1, 3) is a wall, it stops at (1, 2).
    play([(south, stay)] * 3)
    assert sim.positions[0, 0].tolist() == [1, 2]
    sim.set_target_zone(((0, 0), (2, 2)), envs=[1])
    step = sim.step(np.full((2, 2), stay))
    assert sim.target_zone(0) is None and sim.target_zone(1) == ((0, 0), (2, 2))
    assert step.events.in_target_zone.tolist() == [[False, False], [False, False]]
    assert step.truncated is False and step.observations.shape == (2, 2, 7, 5, 5)
    with pytest.raises(ValueError, match="does not lie on the 6x5 map"):
        sim.set_target_zone(((5, 0), (2, 2)))


def test_gathering_configs_name_their_game_and_read_back(gathering: ModuleType) -> None:
    from ctma.pipeline import PipelineConfig
    from ctma.roles.world import SimSpec

    config = gathering.load_pipeline_config()
    assert isinstance(config.game, gathering.GatheringConfig)
    assert config.game.map == (EXAMPLES / "maps" / "gathering.txt").read_text()
    dumped = config.model_dump(mode="json")
    assert dumped["game"]["sim"] == "gathering-vec-v0"
    assert PipelineConfig.model_validate(dumped) == config
    # A Crossing config dumps exactly as before games could be chosen: no `sim` key.
    assert "sim" not in PipelineConfig().model_dump(mode="json")["game"]
    spec = SimSpec(kind="leader", name="l", config=config.game, episode_length=config.game.episode_length)
    assert isinstance(SimSpec.model_validate_json(spec.model_dump_json()).config, gathering.GatheringConfig)
    with pytest.raises(ConfigError, match="unknown game id 'no-such-game'"):
        load_config(PipelineConfig, {"game": {"sim": "no-such-game"}})


def test_the_walker_scout_perceives_the_gathering_map(gathering: ModuleType) -> None:
    game = gathering.load_pipeline_config().game
    world = gathering.WalkerScout().explore(game, seed=0)
    assert world.extent() == (game.grid.width, game.grid.height)
    assert sorted(world.apples()) == sorted(map(tuple, np.argwhere(game.grid.apples).tolist()))
    strategist = registry.make("strategist", "simulate")
    problem = strategist.perceive(world)
    (x, y), (w, h) = problem.goal_zone
    assert x <= 16 and x + w >= 19 and y <= 3 and y + h >= 6  # the 5x5 window over the 3x3 rich pile
    sims = gathering.WalkerScout().build_sims(world, problem)
    assert [s.kind for s in sims] == ["follower_static", "follower_trajectory", "leader"]
    assert all(isinstance(s.config, gathering.GatheringConfig) for s in sims)
    assert sims[2].config.grid.walls.tolist() == game.grid.walls.tolist()


def test_rally_leader_waits_for_a_quorum(gathering: ModuleType) -> None:
    from ctma.roles.leaders import LeaderBase

    game = gathering.load_pipeline_config().game
    leader = registry.make("leader", "rally", quorum=1.0, max_wait=5)
    leader.reset(Problem(goal=(15, 3)), num_envs=2, env_config=game)
    start = leader.zones(0)
    far = np.full((2, 4, 2), -1)
    assert [leader.zones(f, far) for f in range(1, 5)] == [start] * 4  # nobody with it: it waits
    moved = leader.zones(5, far)  # patience ran out
    assert moved != start
    assert type(LeaderBase.from_state_dict(leader.state_dict())) is gathering.RallyLeader


def test_the_same_pipeline_runs_the_second_game_end_to_end(gathering: ModuleType, tmp_path: Path) -> None:
    from ctma.pipeline import Pipeline

    out = tmp_path / "gathering"
    env = {**os.environ, "CTMA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    command = [sys.executable, *SECOND_TINY_COMMAND.split()[1:], "--out", str(out)]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    steps = out / "steps"
    sims = json.loads((steps / "1_scout" / "sims.json").read_text())
    assert {s["config"]["sim"] for s in sims} == {"gathering-vec-v0"}
    leaders = json.loads((steps / "3_leaders" / "leaders.json").read_text())
    assert [c["id"] for c in leaders] == ["none", "goal-straight", "rally"]
    rows = json.loads((steps / "5_evaluate" / "eval.json").read_text())
    assert "temperature baseline" in rows and any(name.startswith("CTMA team (") for name in rows)
    assert all(row["apples_per_agent_mean"] >= 0.0 and row["episodes"] == 2 for row in rows.values())
    assert "rules `gathering-vec-v0`" in (steps / "5_evaluate" / "report.md").read_text()

    class Started:
        names: list[str] = []

        def on_step_start(self, name: str) -> None:
            self.names.append(name)

    # The same config in this process finds every step finished: the game reads back to the same fingerprint.
    config = gathering.load_pipeline_config(overrides=gathering.TINY_OVERRIDES)
    watcher = Started()
    results = Pipeline(config, out, callbacks=[watcher]).run()
    assert list(results) == ["scout", "followers", "leaders", "strategist", "evaluate"] and watcher.names == []


def test_the_second_games_leader_and_strategist_pass_the_role_checks(gathering: ModuleType) -> None:
    from ctma.testing import check_role

    check_role("leader", "rally")  # a leader written on the public hooks leads on the Crossing too
    check_role("strategist", "simulate")


def test_the_readmes_bring_your_own_blocks_are_example_excerpts() -> None:
    """The README's extension sketch quotes examples/ as they are, and its command names files that exist."""
    text = (ROOT / "README.md").read_text().split("## Bring your own game and roles", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```(\w+)\n(.*?)```", text, re.S)
    assert [language for language, _ in blocks] == ["python", "python", "yaml", "bash"]
    sources = [p.read_text() for p in sorted(EXAMPLES.rglob("*")) if p.suffix in (".py", ".yaml")]
    for _language, body in blocks[:3]:
        assert any(body in source for source in sources), f"not an excerpt of examples/:\n{body}"
    command = blocks[3][1].split()
    assert command[:2] == ["ctma", "--plugin"] and command[3] == "run", command
    assert (ROOT / command[2]).is_file() and (ROOT / command[4]).is_file(), command
