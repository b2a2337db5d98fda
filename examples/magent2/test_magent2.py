"""MAgent2 battle through ctma: the game's facts, ctma's conformance checks, and the whole CTMA pipeline at a tiny
budget with its culture swapped by an override (``python -m pytest examples/magent2/test_magent2.py``)."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("magent2", reason='MAgent2 is an extra: pip install -e ".[magent2]"')

import magent2_battle  # noqa: E402  (registers the game, its culture and the lookout scout)

from ctma.sims.protocol import make_vec_sim  # noqa: E402
from ctma.testing import check_culture, check_role, check_sim  # noqa: E402

HERE = Path(__file__).resolve().parent
PLUGIN, CONFIG, TEAM_CONFIG = HERE / "magent2_battle.py", HERE / "battle.yaml", HERE / "train_team_network.yaml"
GAME = magent2_battle.BattleConfig(episode_length=40)  # 6 against 6 on a 16x16 map
TINY = [
    "game.episode_length=30",
    "scout.params.follower_length=20",
    "scout.params.leader_length=30",
    "followers.0.params.episodes=2",
    "followers.0.params.checkpoint_every=1",
    "leader_eval_episodes=1",
    "strategist.train.episodes=1",
    "strategist.train.steps=20",
    "baseline={episodes: 2, steps: 20, t0: 1.0}",
    "evaluation={episodes: 2, steps: 30, gif: false}",
]
"""Every step of examples/magent2/battle.yaml at a smoke-test budget."""


def test_the_game_as_ctma_sees_it() -> None:
    assert (GAME.num_agents, GAME.num_teams, GAME.num_actions) == (6, 1, 21)  # our team alone: THEM are the env's
    assert (GAME.observation_layers, GAME.view_width, GAME.view_depth) == (6, 13, 13)  # 5 layers + the zone's
    assert (GAME.grid.width, GAME.grid.height) == (16, 16) and GAME.grid.walls.sum() == 60  # the wall ring
    them = np.argwhere(GAME.grid.apples)  # THEM stand on the east side, us on the west
    assert len(them) == 6 and them[:, 0].min() > max(x for x, _ in GAME.spawns)


def test_kills_and_hits_are_the_envs() -> None:
    """Our agents played by the scripted opponent's own rule against an idle THEM: every blue agent that dies
    is one kill of ours, and a kill is a hit."""
    game = magent2_battle.BattleConfig(env_kwargs={"map_size": 16, "opponent": "idle"}, episode_length=120)
    sim = make_vec_sim(game, 2)
    sim.reset(seed=3)
    kills = hits = 0
    rng = np.random.default_rng(0)
    for _ in range(120):
        actions = np.full((2, game.num_agents), 6)
        for e, env in enumerate(sim.envs):
            them = np.array(list(magent2_battle.cells(env, 1).values())).reshape(-1, 2)
            for agent, cell in magent2_battle.cells(env, 0).items():
                action = magent2_battle.their_action("scripted", np.array(cell), them, rng)  # its rule, for us
                actions[e, game.agent_names.index(agent)] = action
        step = sim.step(actions)
        assert not (step.events.ate & ~step.events.them_hits).any()
        assert (step.events.fired == (actions >= 13) & step.events.active).all()
        kills, hits = kills + step.events.ate.sum(), hits + step.events.them_hits.sum()
    dead = sum(6 - len(magent2_battle.cells(env, 1)) for env in sim.envs)
    assert kills == dead > 0 and hits >= 5 * dead  # 10 HP, 2 per attack, regrowing: at least 5 hits a kill


def test_the_scripted_opponent_beats_an_idle_team() -> None:
    sim = make_vec_sim(GAME, 1)
    sim.reset(seed=0)
    for _ in range(40):
        step = sim.step(np.full((1, GAME.num_agents), 6))
    assert step.events.active.sum() < GAME.num_agents and not step.events.ate.any()


def test_the_game_culture_and_roles_conform() -> None:
    check_sim(magent2_battle.SIM_ID, game=GAME, cycles=20)
    for culture in ("battle_follower", "pacifist", "pacifist_follower", "warlike"):  # the built-ins read battle too
        check_culture(culture, game=GAME, steps=10)
    check_role("scout", "map-reader", game=GAME)


def test_the_whole_pipeline_at_a_tiny_budget(tmp_path: Path) -> None:
    from ctma.commands.run import run_pipeline
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    run = tmp_path / "run"
    run_pipeline(load_config(PipelineConfig, CONFIG, TINY), run, None)
    report = (run / "steps" / "5_evaluate" / "report.md").read_text()
    assert "CTMA team (" in report and "Scout `map-reader`" in report
    table = (run / "steps" / "4_strategist" / "strategist.md").read_text()  # every pair played, one picked
    assert "Picked: `" in table and all(f"{leader}+fighters" in table for leader in ("none", "charge", "flank"))
    assert all(reward >= 0 for reward in culture_rewards(run))  # battle_follower: the zone and hits, never less


def test_swapping_the_culture_by_an_override(tmp_path: Path) -> None:
    swap = "followers.0.params.culture={id: pacifist_follower, params: {laser_penalty: -1.0, target_reward: 1.0}}"
    run = ctma_run(tmp_path / "pacifists", [*TINY, swap, "steps=[scout, followers]"])
    assert "id: pacifist_follower" in (run / "steps" / "2_followers" / "fighters" / "config.yaml").read_text()
    assert min(culture_rewards(run)) < 0  # at a high temperature some agents attack, and pacifists pay for it


def test_a_big_team_trains_with_one_network(tmp_path: Path) -> None:
    """``train_team_network.yaml`` at a tiny budget: its checkpoint holds one network for the team's 16 agents (the
    one-per-agent default is the learner's own tests' business)."""
    from safetensors.torch import load_file

    region = "crossed_region=[[12, 0], [12, 24]]"  # THEM's half of a 24x24 map: teams of 16
    tiny = ["env.env_kwargs.map_size=24", region, "episodes=1", "steps=10", "evaluation={kind: baseline, episodes: 1}"]
    run = ctma_run(tmp_path / "big", [*tiny, "checkpoint_every=1"], command="train", config=TEAM_CONFIG)
    head = load_file(run / "checkpoints" / "ep000001.safetensors")["trainer.tensors.policy.head.weight"]
    assert head.shape == (1, 21, 256)  # one network: 21 actions from 16 x 4 x 4 features of a 13x13 view
    assert "network_groups: team" in (run / "config.yaml").read_text()


def ctma_run(out: Path, overrides: list[str], command: str = "run", config: Path = CONFIG) -> Path:
    """``ctma --plugin magent2_battle.py COMMAND CONFIG --out OUT --set ...``, as a user runs it."""
    sets = [arg for item in overrides for arg in ("--set", item)]
    line = [sys.executable, "-m", "ctma.cli", "--plugin", str(PLUGIN), command, str(config), "--out", str(out), *sets]
    done = subprocess.run(line, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def culture_rewards(run: Path) -> list[float]:
    with open(run / "steps" / "2_followers" / "fighters" / "metrics.csv", newline="") as file:
        return [float(row["culture_reward"]) for row in csv.DictReader(file)]


def test_the_pages_state_the_plugins_size() -> None:
    """The size README.md and docs/games.md give is the plugin's (``grep -cv '^\\s*#\\|^\\s*$'``)."""
    code = [line for line in PLUGIN.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")]
    for page in (HERE / "README.md", HERE.parents[1] / "docs" / "games.md"):
        assert f"{len(code)} lines of code" in page.read_text(), page


def load_results_script() -> Any:
    """examples/magent2/results.py as a module of its own name (examples/pursuit has a results.py too)."""
    spec = importlib.util.spec_from_file_location("magent2_results", HERE / "results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_summary_is_computed_from_the_seeds_rows() -> None:
    """results.py's summary from given per-seed rows (no training): the means are the rows' means, each interval
    holds its mean inside the seeds' range, and the paired difference is the mean of the per-seed differences."""
    summary_of = load_results_script().summary_of
    rows = {
        "100": {"ctma": 0.5, "flat": 0.2, "random": 0.0, "ctma_team": "CTMA team (charge+fighters)"},
        "101": {"ctma": 0.3, "flat": 0.3, "random": 0.1, "ctma_team": "CTMA team (none+fighters)"},
        "102": {"ctma": 0.4, "flat": 0.1, "random": 0.0, "ctma_team": "CTMA team (flank+fighters)"},
    }
    summary = summary_of(rows)
    assert set(summary) == {"ctma", "flat", "random", "ctma_minus_flat"}
    differences = [rows[s]["ctma"] - rows[s]["flat"] for s in rows]
    for key, values in [
        *((team, [rows[s][team] for s in rows]) for team in ("ctma", "flat", "random")),
        ("ctma_minus_flat", differences),
    ]:
        mean, (low, high) = summary[key]["mean"], summary[key]["ci"]
        assert mean == pytest.approx(np.mean(values)), key
        assert min(values) - 1e-12 <= low <= mean <= high <= max(values) + 1e-12, key
    assert summary["ctma_minus_flat"]["ci"][1] > summary["ctma_minus_flat"]["ci"][0]  # seeds differ: a real interval
    same = summary_of({str(s): {"ctma": 0.25, "flat": 0.25, "random": 0.0} for s in range(3)})
    assert same["ctma_minus_flat"] == {"mean": 0.0, "ci": [0.0, 0.0]}  # no difference on any seed: none at all


def test_the_results_summary_refuses_rows_it_cannot_read() -> None:
    summary_of = load_results_script().summary_of
    with pytest.raises(ValueError, match="rows is empty"):
        summary_of({})
    with pytest.raises(ValueError, match=r"seed 7's row lacks \['flat'\]"):
        summary_of({"7": {"ctma": 0.1, "random": 0.0}})
