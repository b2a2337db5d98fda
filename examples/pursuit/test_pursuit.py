"""The pursuit plugin's own tests: ctma's conformance checks on its game and roles, its events against the env's
own rewards, the whole pipeline at a smoke-test budget, a swapped culture, and the missing extra.

Run them as a plugin author would: ``python -m pytest examples/pursuit``.
"""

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
import torch
import yaml

from ctma import registry

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PLUGIN, CONFIG = HERE / "pursuit.py", HERE / "pursuit.yaml"

TINY_OVERRIDES: list[str] = [
    "scout.params={follower_length: 20, leader_length: 20}",
    "followers.0.params.episodes=2",
    "followers.0.params.checkpoint_every=1",
    "leader_eval_episodes=1",
    "leaders.2.train={generations: 1, population: 2, episodes_per_candidate: 1, final_episodes: 1, steps: 20}",
    "strategist.train.episodes=1",
    "baseline={episodes: 2, steps: 20, t0: 1.0, culture: {id: individualist}}",
    "evaluation={episodes: 2, steps: 20, gif: false}",
]
"""Every pipeline step at a smoke-test budget (README.md shows the same overrides)."""
SWAPPED_CULTURE = "followers.0.params.culture={id: individualist}"
"""The culture swap README.md shows: the env's rewards alone, no pay for staying in the zone."""


def load(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """examples/pursuit/pursuit.py, imported into copies of the registry's tables (its plugins vanish after)."""
    registry.namespaces()
    for namespace in ("sim", "game", "scout", "strategist"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    spec = importlib.util.spec_from_file_location("pursuit_plugin", PLUGIN)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "pursuit_plugin", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def pursuit(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    return load(monkeypatch)


def test_the_game_and_roles_pass_ctmas_conformance_checks(pursuit: ModuleType) -> None:
    from ctma.testing import check_culture, check_role, check_sim

    game = pursuit.PursuitConfig(episode_length=30)
    assert (game.num_agents, game.observation_layers, game.view_width, game.view_depth, game.num_actions) == (
        8, 4, 7, 7, 5)  # fmt: skip
    assert game.grid.walls.sum() == 63 and game.grid.apples.sum() > 0  # the centre obstacle; evaders as food
    check_sim("pursuit-vec-v0", game=game, cycles=30)
    check_culture("pacifist_follower", game=game, steps=10)
    check_role("scout", "map-reader", game=game, params={"follower_length": 20, "leader_length": 20})


def test_ate_is_taking_part_in_a_catch_as_the_envs_own_rewards_say(pursuit: ModuleType) -> None:
    from ctma.sims.protocol import make_vec_sim

    # Unshared rewards: a pursuer's reward holds the catch reward (5) exactly when it helped surround an evader.
    rules = {"x_size": 8, "y_size": 8, "n_evaders": 12, "shared_reward": False, "catch_reward": 5.0}
    sim = make_vec_sim(pursuit.PursuitConfig(env_kwargs=rules, episode_length=100), 2)
    sim.reset(seed=0)
    rng = np.random.default_rng(0)
    took_part = caught = 0
    for _ in range(100):
        step = sim.step(rng.integers(0, 5, (2, 8)))
        np.testing.assert_array_equal(step.events.ate, step.rewards > 2.5)
        took_part += int(step.events.ate.sum())
        caught += int(step.events.caught[:, 0].sum())
    gone = sum(int(env.unwrapped.env.evaders_gone.sum()) for env in sim.envs)
    assert caught == gone > 0 and took_part >= caught  # each catch needs at least one pursuer beside it


def failing_parallel_env(**kwargs: object) -> object:
    """``pursuit_v6``, whose step 15 of an episode raises while ``PURSUIT_TEST_FAIL`` is set: an env with a bug
    that the actual game's 20-step episodes reach and the 10-step episodes of the scout's sims do not."""
    from pettingzoo.sisl import pursuit_v6

    env = pursuit_v6.parallel_env(**kwargs)
    step = env.step

    def failing(actions: dict) -> object:
        if os.environ.get("PURSUIT_TEST_FAIL") and env.unwrapped.env.frames >= 15:
            raise IndexError("evader 31 of 30")
        return step(actions)

    env.step = failing
    return env


def _tiny_run(out: Path, *extra: str, **environ: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "CTMA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **environ}
    sets = [arg for item in [*TINY_OVERRIDES, *extra] for arg in ("--set", item)]
    command = [sys.executable, "-m", "ctma.cli", "--plugin", str(PLUGIN), "run", str(CONFIG), "--out", str(out), *sets]
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


def test_the_whole_pipeline_runs_on_pursuit(tmp_path: Path) -> None:
    done = _tiny_run(tmp_path / "pursuit")
    assert done.returncode == 0, done.stderr[-3000:]
    steps = tmp_path / "pursuit" / "steps"
    sims = json.loads((steps / "1_scout" / "sims.json").read_text())
    assert [s["kind"] for s in sims] == ["follower_static", "follower_trajectory", "leader"]
    assert {s["config"]["sim"] for s in sims} == {"pursuit-vec-v0"}
    leaders = [c["name"] for c in json.loads((steps / "3_leaders" / "leaders.json").read_text())]
    assert leaders == ["none", "straight", "learned"]
    report = json.loads((steps / "4_strategist" / "report.json").read_text())
    table = report["table"]
    assert table["pairs"] == [f"{name}+pursuers" for name in leaders] and table["sims"] == ["leader"]
    assert report["picked"] == report["ranking"][0] and sorted(report["ranking"]) == sorted(table["pairs"])
    rows = json.loads((steps / "5_evaluate" / "eval.json").read_text())
    assert "temperature baseline" in rows and f"CTMA team ({report['picked']})" in rows
    assert all(row["episodes"] == 2 and row["apples_per_agent_mean"] >= 0 for row in rows.values())
    page = (steps / "5_evaluate" / "report.md").read_text()
    assert "rules `pursuit-vec-v0`" in page and "Catches taken part in" in page


def test_an_env_that_raises_mid_episode_stops_the_run_in_one_line_and_it_resumes(tmp_path: Path) -> None:
    out, buggy = tmp_path / "buggy", "game.env=test_pursuit:failing_parallel_env"
    short = [buggy, "scout.params={follower_length: 10, leader_length: 10}", "leaders.2.train.steps=10"]
    failed = _tiny_run(out, *short, PURSUIT_TEST_FAIL="1", PYTHONPATH=str(HERE))
    assert failed.returncode == 2, failed.stderr[-3000:]
    error = [line for line in failed.stderr.splitlines() if "error" in line]
    assert len(error) == 1 and error[0].startswith("ctma run: error: pettingzoo env 'pursuit_v6' raised in step at")
    assert "IndexError: evader 31 of 30" in error[0]
    steps = out / "steps"
    assert [(steps / name / "result.json").is_file() for name in ("1_scout", "4_strategist", "5_evaluate")] == [
        True, True, False]  # fmt: skip
    fixed = _tiny_run(out, *short, PYTHONPATH=str(HERE))  # the env fixed, the same command: step 5 alone runs
    assert fixed.returncode == 0, fixed.stderr[-3000:]
    assert "step strategist: already finished" in fixed.stderr + fixed.stdout
    assert (steps / "5_evaluate" / "eval.json").is_file()


def test_a_swapped_culture_trains_the_followers_with_it(pursuit: ModuleType, tmp_path: Path) -> None:
    from ctma.config import load_config
    from ctma.pipeline import Pipeline, PipelineConfig

    config = load_config(PipelineConfig, CONFIG, [*TINY_OVERRIDES, SWAPPED_CULTURE])
    assert config.followers[0].params["culture"] == {"id": "individualist"}
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        Pipeline(config, tmp_path / "swapped").run(stop_after="followers")
    finally:
        torch.set_num_threads(before)
    trained = yaml.safe_load((tmp_path / "swapped" / "steps" / "2_followers" / "pursuers" / "config.yaml").read_text())
    assert trained["culture"] == {"id": "individualist", "params": {}}


def test_without_the_sisl_extra_the_plugin_says_which_extra_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pettingzoo.sisl", None)  # as if PettingZoo's SISL games were not installed
    with pytest.raises(ImportError) as error:
        load(monkeypatch)
    message = str(error.value)
    assert "\n" not in message and message.endswith('pip install -e ".[sisl]"')


def test_docs_games_quotes_the_plugin_and_its_yaml_as_they_are() -> None:
    page = (ROOT / "docs" / "games.md").read_text()
    blocks = {kind: [] for kind in ("python", "yaml")}
    for kind, body in re.findall(r"```(python|yaml)\n(.*?)```", page, flags=re.S):
        blocks[kind].append(body)
    assert blocks["python"] and blocks["yaml"]
    assert all(body in PLUGIN.read_text() for body in blocks["python"])
    assert all(body in CONFIG.read_text() for body in blocks["yaml"])
