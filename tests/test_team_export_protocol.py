"""Each follower exports and restores itself (``Follower.export_team_part`` / ``restore_team_part``): a follower
defined here, registered through the public plugin API, exports into a team directory, ships (every tensor file's
SHA-256 checked on load) and evaluates through ``ctma --plugin FILE evaluate TEAM_DIR`` as a built-in does; a
follower without the protocol is refused in one line; ``ctma.teams`` dispatches on no role id."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import yaml

from ctma.cli import main
from ctma.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]

RUN = {
    "name": "relaygrid",
    "seed": 3,
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "evaluation": {"kind": "baseline", "steps": 30},
}
"""One tiny baseline run with two checkpoints (its evaluation: 30-step episodes)."""

PLUGIN = '''
"""A test-defined follower: every agent acts with a run's early checkpoint until step `switch_at`, then with its
late one. It is nothing ctma ships: it exports and restores itself through the documented protocol."""

from collections.abc import Mapping
from typing import Any

from ctma.config import ConfigError, StrictModel
from ctma.learn.rollout import PolicyActor
from ctma.roles import register_role
from ctma.roles.assembled import TrainedRun, trained_policy
from ctma.roles.base import TEAM_NETWORKS_FILE, Follower, TeamExport

LATE_FILE = "late.safetensors"


class RelayConfig(StrictModel):
    run_dir: str
    early: int = 1
    late: int = 2
    switch_at: int = 8
    temperature: float = 0.7


class RelayActor:
    def __init__(self, early, late, temperature, seed, switch_at):
        self.actors = (PolicyActor(early, temperature, seed), PolicyActor(late, temperature, seed + 1))
        self.switch_at, self.step = switch_at, 0

    def reset(self):
        self.step = 0

    def after_step(self, events):
        self.step += 1

    def probs(self, obs):
        return self.actors[self.step >= self.switch_at].probs(obs)

    def __call__(self, obs):
        return self.actors[self.step >= self.switch_at](obs)


@register_role("follower", "relay-test")
class RelayFollower(Follower):
    """Early networks, then late ones (a test's plugin)."""

    Config = RelayConfig

    def train(self, sims, *, seed=0, **options):
        raise ConfigError("relay-test does not train")

    def actor(self, *, seed=0, **options):
        cfg = self.config
        early = trained_policy(TrainedRun(run_dir=cfg.run_dir, checkpoint=cfg.early))
        late = trained_policy(TrainedRun(run_dir=cfg.run_dir, checkpoint=cfg.late))
        return RelayActor(early, late, cfg.temperature, seed, cfg.switch_at)

    def export_team_part(self, exporter):
        cfg = self.config
        early, late = exporter.trained(cfg.run_dir, cfg.early), exporter.trained(cfg.run_dir, cfg.late)
        spec = {**early.spec.model_dump(), "name": "relay", "temperature": cfg.temperature,
                "description": f"{early.spec.description}, then from step {cfg.switch_at} {late.spec.description}"}
        networks = {TEAM_NETWORKS_FILE: early.policy, LATE_FILE: late.policy}
        return TeamExport(spec=spec, networks=networks, params={"switch_at": cfg.switch_at})

    @classmethod
    def restore_team_part(cls, spec, networks: Mapping[str, Any]):
        early, late = networks[spec.networks.file], networks[LATE_FILE]
        switch_at = int(spec.follower.params["switch_at"])
        return lambda seed: RelayActor(early, late, spec.temperature, seed, switch_at)


@register_role("follower", "bare-test")
class BareFollower(Follower):
    """A follower that implements no export (a test's plugin)."""

    def train(self, sims, *, seed=0, **options):
        return {}

    def actor(self, **options):
        raise NotImplementedError
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ModuleType]:
    """The plugin file, and the module it is once imported here (its followers registered in this process)."""
    path = tmp_path_factory.mktemp("plugin") / "relay_plugin.py"
    path.write_text(PLUGIN)
    spec = importlib.util.spec_from_file_location("relay_plugin_under_test", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return path, module


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("relay")
    config = path / "run.yaml"
    config.write_text(yaml.safe_dump(RUN, sort_keys=False))
    assert main(["train", str(config), "--out", str(path / "run"), "--no-progress"]) == 0
    return path / "run"


def relay(run_dir: Path) -> dict:
    return {"id": "relay-test", "params": {"run_dir": str(run_dir), "switch_at": 8, "temperature": 0.7}}


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ctma.cli", *args], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)


def direct_evaluation(follower: object, team: object, episodes: int) -> list[tuple[list, list]]:
    """The team's evaluation played with the follower's own actor (its run directory, not the team's files)."""
    from ctma.eval.protocol import evaluate
    from ctma.seeding import derive_seed
    from ctma.teams.teams import _with_episodes

    evaluation = team.spec.evaluation  # type: ignore[attr-defined]
    base = derive_seed(evaluation.seed, "eval", evaluation.checkpoint or 0)
    report = evaluate(lambda case, num_envs: follower.actor(seed=derive_seed(base, case)),  # type: ignore[attr-defined]
                      team.spec.game, _with_episodes(evaluation.protocol, episodes), factory=True)  # type: ignore[attr-defined]
    return [(case.crossed, case.apples_per_agent) for case in report.cases]


def test_a_plugin_follower_exports_ships_and_evaluates_like_a_built_in(
    plugin: tuple[Path, ModuleType], run_dir: Path, tmp_path: Path
) -> None:
    from ctma.roles import make_role
    from ctma.teams import load_team, team_from_follower, write_team_dir

    team = team_from_follower(relay(run_dir))
    written = write_team_dir(team, tmp_path / "teams")
    assert sorted(p.name for p in written.iterdir()) == ["late.safetensors", "networks.safetensors", "team.json"]
    spec = json.loads((written / "team.json").read_text())
    assert spec["format"] == "ctma-team-v2" and spec["name"] == "relay" and spec["temperature"] == 0.7
    assert spec["follower"]["id"] == "relay-test" and spec["follower"]["params"] == {"switch_at": 8}
    late = spec["follower"]["networks"][0]
    import hashlib

    assert late["file"] == "late.safetensors"
    assert hashlib.sha256((written / "late.safetensors").read_bytes()).hexdigest() == late["sha256"]
    assert (written / "late.safetensors").read_bytes() != (written / "networks.safetensors").read_bytes()
    # Shipped: a fresh process evaluates the directory with the plugin loaded, as it evaluates a built-in team,
    # and its numbers are those of the follower's own actor (read from its run, not from the team's files).
    out = tmp_path / "eval.json"
    done = cli("--plugin", str(plugin[0]), "evaluate", str(written), "--episodes", "2", "--json", str(out),
               "--no-progress")
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    assert result["kind"] == "directory" and result["episodes"] == 2 and result["steps"] == 30
    follower = make_role("follower", "relay-test", relay(run_dir)["params"])
    assert [(c["crossed"], c["apples_per_agent"]) for c in result["cases"]] == direct_evaluation(follower, team, 2)
    in_process = team.evaluate(episodes=2)
    assert in_process.apples_per_agent_mean == result["apples_per_agent_mean"]
    # Read back, the team acts as the follower itself does, step for step: its early networks, then its late ones.
    restored, own = load_team(written).actor(5), follower.actor(seed=5)
    rng = np.random.default_rng(0)
    shape = (1, team.spec.num_agents, team.policy.view_width, team.policy.view_depth)
    for step in range(12):
        obs = rng.integers(0, 256, shape, dtype=np.uint8)
        assert np.array_equal(restored.probs(obs), own.probs(obs)), step
        if step >= 8:
            assert not np.array_equal(restored.probs(obs), restored.actors[0].probs(obs))  # the late networks act
        restored.after_step(None)
        own.after_step(None)


def test_a_plugin_team_without_its_plugin_is_refused_in_one_line(
    plugin: tuple[Path, ModuleType], run_dir: Path, tmp_path: Path
) -> None:
    from ctma.teams import team_from_follower, write_team_dir

    written = write_team_dir(team_from_follower(relay(run_dir)), tmp_path / "teams")
    done = cli("evaluate", str(written), "--episodes", "1", "--json", str(tmp_path / "never.json"), "--no-progress")
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "its follower 'relay-test' is not registered" in lines[0] and "--plugin" in lines[0]
    assert not (tmp_path / "never.json").exists()


def test_a_changed_tensor_file_or_record_of_a_plugin_team_is_refused(
    plugin: tuple[Path, ModuleType], run_dir: Path, tmp_path: Path
) -> None:
    from ctma.teams import load_team, team_from_follower, write_team_dir

    written = write_team_dir(team_from_follower(relay(run_dir)), tmp_path / "teams")
    data = bytearray((written / "late.safetensors").read_bytes())
    data[-3] ^= 0x01  # one bit of one weight of the follower's own file
    (written / "late.safetensors").write_bytes(bytes(data))
    with pytest.raises(ConfigError, match=r"late.safetensors does not match the SHA-256 in team.json"):
        load_team(written)
    written = write_team_dir(team_from_follower(relay(run_dir)), tmp_path / "again")
    text = (written / "team.json").read_text()
    (written / "team.json").write_text(text.replace('"switch_at": 8', '"switch_at": 9'))
    with pytest.raises(ConfigError, match=r"does not match its own sha256"):
        load_team(written)


def test_networks_that_differ_from_the_recorded_digest_are_not_written(
    plugin: tuple[Path, ModuleType], run_dir: Path, tmp_path: Path
) -> None:
    """A team whose follower's file holds other states than its spec's digest says is refused, nothing written."""
    from ctma.teams import NetworkTeam, team_from_follower, write_team_dir

    team = team_from_follower(relay(run_dir))
    swapped = NetworkTeam(team.spec, team.policy, team.source, team.kind, networks={"late.safetensors": team.policy})
    with pytest.raises(ConfigError, match=r"late.safetensors differs from the SHA-256 its spec records"):
        write_team_dir(swapped, tmp_path / "teams")
    assert not (tmp_path / "teams" / "relay").exists()


def test_a_follower_without_the_protocol_is_refused_in_one_line_naming_it_and_the_method(
    plugin: tuple[Path, ModuleType],
) -> None:
    from ctma.teams import team_from_follower

    with pytest.raises(ConfigError) as bare:
        team_from_follower({"id": "bare-test"})
    message = str(bare.value)
    assert "'bare-test'" in message and "BareFollower.export_team_part" in message and "\n" not in message
    with pytest.raises(ConfigError) as restore:
        plugin[1].BareFollower.restore_team_part(None, {})
    assert "'bare-test'" in str(restore.value) and "restore_team_part" in str(restore.value)
    with pytest.raises(ConfigError, match=r"follower 'zone-seeking' is scripted: it has no trained networks"):
        team_from_follower({"id": "zone-seeking"})
    with pytest.raises(ConfigError, match=r"unknown follower id|no-such-follower"):
        team_from_follower({"id": "no-such-follower"})


def test_a_built_in_follower_exports_through_the_protocol_to_the_bytes_it_always_had(
    run_dir: Path, tmp_path: Path
) -> None:
    """The reinforce follower's export is its run's checkpoint, byte for byte as team_from_train_run writes it (no
    ``follower`` key: its layout names it), and it restores as the built-in it is."""
    from ctma.teams import team_from_follower, team_from_train_run, write_team_dir
    from ctma.teams.spec import follower_record

    exported = team_from_follower({"id": "reinforce", "params": {"run_dir": str(run_dir)}}, name="tiny")
    plain = team_from_train_run(run_dir, name="tiny")
    one, two = write_team_dir(exported, tmp_path / "one"), write_team_dir(plain, tmp_path / "two")
    for name in ("team.json", "networks.safetensors"):
        assert (one / name).read_bytes() == (two / name).read_bytes()
    assert "follower" not in json.loads((one / "team.json").read_text())
    assert follower_record(exported.spec).id == "reinforce"
    hot = team_from_follower({"id": "reinforce", "params": {"run_dir": str(run_dir), "eval_temperature": 2.0}})
    assert hot.spec.temperature == 2.0 and hot.spec.follower is None


def test_ctma_teams_dispatches_on_no_role_id() -> None:
    dispatch = re.compile(r"\.id\s*(==|!=)|\bid\s+(not\s+)?in\s*[(\[{]")
    found = [f"{path.name}:{number}: {line.strip()}"
             for path in sorted((ROOT / "ctma" / "teams").glob("*.py"))
             for number, line in enumerate(path.read_text().splitlines(), 1) if dispatch.search(line)]
    assert not found, found
