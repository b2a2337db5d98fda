"""Split follower teams (``ctma.roles.split``): agents acting with the networks of several trained teams, as a
strategist candidate built from a pipeline's trained followers, and exported and evaluated as a team."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from ctma.cli import main
from ctma.config import ConfigError, load_config
from ctma.games.crossing import CrossingConfig, CrossingVecEnv
from ctma.games.crossing.strategist.training import MasterPolicyTrainConfig, SplitCandidate
from ctma.io.runs import RunDir
from ctma.roles import SplitFollower, make_role
from ctma.roles.strategist import FollowerCandidate
from ctma.training.run import load_trainer

TINY_RUN = {
    "name": "tiny",
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "evaluation": {"kind": "baseline", "steps": 40},
}


def train_tiny(path: Path, seed: int) -> Path:
    config = path / f"run{seed}.yaml"
    config.write_text(yaml.safe_dump({**TINY_RUN, "seed": seed}, sort_keys=False))
    assert main(["train", str(config), "--out", str(path / f"run{seed}"), "--no-progress"]) == 0
    return path / f"run{seed}"


@pytest.fixture(scope="module")
def two_teams(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    path = tmp_path_factory.mktemp("split")
    return train_tiny(path, 5), train_tiny(path, 9)


def tiny_two_follower_pipeline(*overrides: str):  # type: ignore[no-untyped-def]
    """The demo pipeline at the tiny budget with two trained follower teams: `zone_follower` (the demo's) and
    `eater` (no zone, pacifist, trained in the leader sim), and more ``key=value`` overrides."""
    from test_pipeline import TINY

    from ctma.commands.demo import demo_config_path
    from ctma.pipeline import PipelineConfig

    tiny = "episodes: 2, steps: 20, checkpoint_every: 1"
    followers = (
        f"followers=[{{id: reinforce, name: zone_follower, params: {{{tiny}, t0: 1.5}}}}, "
        f"{{id: reinforce, name: eater, params: {{{tiny}, t0: 1.0, sim_kinds: [leader], culture: {{id: pacifist}}}}}}]"
    )
    return load_config(PipelineConfig, demo_config_path(), [*TINY, followers, *overrides, "evaluation.gif=false"])


def run_and_export(config, tmp_path: Path, pair: tuple[str, str], name: str) -> tuple[dict, Path]:  # type: ignore[no-untyped-def]
    """Run a tiny pipeline whose strategist must choose ``pair``, export its team as ``name``: the evaluate step's
    row of the chosen team and the exported team directory."""
    from test_teams import export

    from ctma.pipeline import Pipeline

    path = tmp_path / "pipeline"
    results = Pipeline(config, path).run()
    assert (results["strategist"].choice.leader, results["strategist"].choice.follower) == pair
    row = json.loads((path / "steps" / "5_evaluate" / "eval.json").read_text())[results["evaluate"].team]
    done = export(str(path), "--name", name, "--out", str(tmp_path / "teams"))
    assert done.returncode == 0, done.stderr
    return row, tmp_path / "teams" / name


def team_policy(run_dir: Path):  # type: ignore[no-untyped-def]
    _, trainer, _ = load_trainer(RunDir.open(run_dir), None)
    return trainer.policy_for_run(0)


def split_params(a: Path, b: Path, agents_a: list[int]) -> dict:
    rest = [i for i in range(10) if i not in agents_a]
    return {"parts": [{"run_dir": str(a), "agents": agents_a}, {"run_dir": str(b), "agents": rest}]}


def test_each_agent_acts_with_the_network_of_the_part_that_lists_it(two_teams: tuple[Path, Path]) -> None:
    a, b = two_teams
    follower = make_role("follower", "split", split_params(a, b, [0, 7]))
    assert isinstance(follower, SplitFollower)
    policy = follower.policy()
    team_a, team_b = team_policy(a), team_policy(b)
    for agent in range(10):
        source = team_a if agent in (0, 7) else team_b
        mine, theirs = policy.member_state_dict(agent), source.member_state_dict(agent)
        assert all(torch.equal(mine[k], theirs[k]) for k in theirs), agent
    # The actor's action probabilities are each part's own, agent by agent, on the game's real observations.
    env = CrossingVecEnv(2, CrossingConfig(episode_length=40))
    obs = env.reset(packed=True)
    for _ in range(15):
        obs = env.step(np.random.default_rng(0).integers(0, 8, size=(2, 10)), packed=True).observations
    probs = follower.actor(seed=3).probs(obs)
    from ctma.learn.rollout import PolicyActor

    probs_a, probs_b = PolicyActor(team_a, 1.0).probs(obs), PolicyActor(team_b, 1.0).probs(obs)
    expected = np.where(np.isin(np.arange(10), [0, 7])[None, :, None], probs_a, probs_b)
    np.testing.assert_allclose(probs, expected, rtol=1e-5, atol=1e-7)
    assert not np.allclose(probs_a, probs_b)  # the two teams differ, so the test can tell them apart


def test_the_split_role_is_registered_with_a_strict_config(two_teams: tuple[Path, Path]) -> None:
    from ctma.testing import check_role_config

    check_role_config("follower", "split", params=split_params(*two_teams, [0, 1]))


@pytest.mark.parametrize(
    ("agents", "message"),
    [([[0, 1], [1, 2, 3, 4, 5, 6, 7, 8, 9]], "0..N-1, each in exactly one part"),
     ([[0, 1], [3, 4, 5, 6, 7, 8, 9]], "0..N-1, each in exactly one part"),
     ([[0, 0], [1, 2, 3, 4, 5, 6, 7, 8, 9]], "distinct indices")],
)
def test_parts_must_cover_the_team_once(two_teams: tuple[Path, Path], agents: list, message: str) -> None:
    a, b = two_teams
    params = {"parts": [{"run_dir": str(a), "agents": agents[0]}, {"run_dir": str(b), "agents": agents[1]}]}
    with pytest.raises(ConfigError, match=message):
        make_role("follower", "split", params)


def test_a_part_of_another_team_size_is_refused(two_teams: tuple[Path, Path]) -> None:
    a, _ = two_teams
    follower = make_role("follower", "split", {"parts": [{"run_dir": str(a), "agents": [0, 1, 2]}]})
    with pytest.raises(ConfigError, match="team of 10 agents; the split team has 3"):
        follower.actor(seed=0)


def test_a_split_team_does_not_train(two_teams: tuple[Path, Path]) -> None:
    with pytest.raises(ConfigError, match="a split follower team does not train: train its parts"):
        make_role("follower", "split", split_params(*two_teams, [0])).train([])


def test_a_split_candidate_takes_its_parts_from_the_trained_followers(two_teams: tuple[Path, Path]) -> None:
    a, b = two_teams
    trained = [
        FollowerCandidate(name="eater", id="reinforce", params={"run_dir": str(a)}),
        FollowerCandidate(name="harvester", id="reinforce", params={"run_dir": str(b)}),
    ]
    candidate = SplitCandidate(name="split", parts={"eater": [0, 1], "harvester": list(range(2, 10))})
    made = candidate.follower_candidate(trained)
    assert made.id == "split" and made.name == "split"
    assert made.params["parts"] == [
        {"run_dir": str(a), "agents": [0, 1]}, {"run_dir": str(b), "agents": list(range(2, 10))}
    ]
    with pytest.raises(ConfigError, match=r"\['cook'\] are not trained followers of this pipeline; trained: "):
        SplitCandidate(name="s", parts={"cook": [0]}).follower_candidate(trained)
    with pytest.raises(ConfigError, match="each in exactly one part"):
        SplitCandidate(name="s", parts={"eater": [0, 1], "harvester": [1]}).follower_candidate(trained)
    settings = MasterPolicyTrainConfig(split_followers=[candidate.model_dump()])
    assert settings.split_followers[0].name == "split"


def test_a_pipeline_strategist_choosing_a_split_team_exports_it_and_it_evaluates_as_the_pipeline_did(
    tmp_path: Path,
) -> None:
    from test_teams import evaluate_json


    split = (
        "strategist.train.split_followers="
        "[{name: split, parts: {eater: [0, 1], zone_follower: [2, 3, 4, 5, 6, 7, 8, 9]}}]"
    )
    config = tiny_two_follower_pipeline(split, "strategist.train.pairs=[[straight, split]]")
    row, team_dir = run_and_export(config, tmp_path, ("straight", "split"), "tiny-split")
    spec = json.loads((team_dir / "team.json").read_text())
    assert [part["agents"] for part in spec["parts"]] == [[0, 1], [2, 3, 4, 5, 6, 7, 8, 9]]
    assert [part["culture"]["id"] for part in spec["parts"]] == ["pacifist", "pacifist_follower"]
    assert spec["leader"]["name"] == "straight" and spec["temperature"] == 1.0
    exported = evaluate_json(tmp_path, str(team_dir), name="exported.json")
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps"):
        assert exported[key] == row[key]
