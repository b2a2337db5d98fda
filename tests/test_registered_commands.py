"""The commands serve what games and plugins register: ``ctma presets``, ``ctma train preset:NAME``,
``ctma evaluate pretrained:NAME``, ``ctma demo [NAME]`` and ``ctma reproduce [--of NAME]`` look their names up in
the registry (:func:`ctma.registry.register_preset` and the others), so a plugin loaded with ``ctma --plugin F``
is served exactly like the Crossing, and the Crossing's own entries are what they were.
"""

from __future__ import annotations

import json
import shutil
import textwrap
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
import yaml

from ctma import registry
from ctma.cli import main
from ctma.config import load_config
from ctma.io.runs import RunDir
from ctma.pipeline import PipelineConfig

KINDS = (registry.PRESET, registry.TEAM, registry.DEMO, registry.REPRODUCTION)

TINY_PRESET = {
    "name": "tiny_follower",
    "seed": 3,
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist_follower"},
    "zones": {"kind": "static", "name": "s1"},
}
"""The preset the test's plugin registers: two 20-step episodes."""

PLUGIN = '''
"""A test's plugin: a preset, a shipped team (a copy of the Crossing's baseline under another name), a demo."""

from pathlib import Path

from ctma import registry

HERE = Path(__file__).parent
PRESET = {preset}

registry.register_preset("tiny_follower", lambda: dict(PRESET), description="two 20-step episodes")
registry.register_team("mine", lambda: HERE / "mine")
registry.register_demo("tiny", lambda: HERE / "tiny.yaml", game="crossing-vec-v0", showcase=("mine",))


def echo(out, experiments=None, **options):
    """A grid that trains nothing: its report is what it was asked."""
    import json

    report = Path(out) / "report.md"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(json.dumps({{"experiments": experiments, **options}}, sort_keys=True))
    return report


registry.register_reproduction("echo", echo, game="crossing-vec-v0", experiments=("small", "large"))
'''


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The plugin file beside its team directory and demo config; what it registers vanishes after the test."""
    registry.namespaces()  # the built-ins load first: they stay in the real tables
    for namespace in KINDS:
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    folder = tmp_path / "plugin"
    folder.mkdir()
    shutil.copytree(Path(str(crossing_data() / "pretrained" / "baseline")), folder / "mine")
    demo = yaml.safe_load((crossing_data() / "presets" / "demo.yaml").read_text())
    (folder / "tiny.yaml").write_text(yaml.safe_dump({**demo, "seed": 7}))
    path = folder / "my_entries.py"
    path.write_text(textwrap.dedent(PLUGIN.format(preset=repr(TINY_PRESET))))
    return path


def crossing_data() -> Any:
    return resources.files("ctma.games.crossing")


def output(capsys: pytest.CaptureFixture[str], argv: list[str], code: int = 0) -> tuple[str, str]:
    assert main(argv) == code
    captured = capsys.readouterr()
    return captured.out, captured.err


def test_presets_lists_the_papers_presets_in_its_order(capsys: pytest.CaptureFixture[str]) -> None:
    """The Crossing's presets are the paper's 26 (Tables 3-5: 16 baselines, 6 static zones, 4 trajectories)."""
    lines = output(capsys, ["presets"])[0].splitlines()
    assert len(lines) == 26
    assert lines[0] == "baseline_t1.0_300: 300 steps, culture pacifist, zones {'kind': 'none'}"
    assert lines[4:7] == [
        "baseline_t1.5_300: 300 steps, culture pacifist, zones {'kind': 'none'}",
        "baseline_t1.5_600: 600 steps, culture pacifist, zones {'kind': 'none'}",
        "baseline_t1.5_1200: 1200 steps, culture pacifist, zones {'kind': 'none'}",
    ]
    assert sum(line.startswith("static_") for line in lines) == 6
    assert lines[-1].startswith("traj_T8_t2.0: 500 steps, culture pacifist_follower, zones {'kind': 'trajectory'")


def test_a_plugins_preset_is_listed_written_and_trained_like_a_built_in(
    plugin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, _ = output(capsys, ["--plugin", str(plugin), "presets", "--write", str(tmp_path / "yaml")])
    lines = out.splitlines()
    assert len(lines) == 27 and lines[-1] == "tiny_follower: two 20-step episodes"
    written = tmp_path / "yaml" / "tiny_follower.yaml"
    assert yaml.safe_load(written.read_text()) == TINY_PRESET
    assert (tmp_path / "yaml" / "baseline_t1.0_300.yaml").is_file()
    # preset:NAME trains the run its YAML file trains, episode by episode.
    output(capsys, ["train", "preset:tiny_follower", "--out", str(tmp_path / "preset"), "--no-progress"])
    output(capsys, ["train", str(written), "--out", str(tmp_path / "file"), "--no-progress"])
    runs = [RunDir.open(tmp_path / name, kind="train") for name in ("preset", "file")]
    rows = [[{k: v for k, v in row.items() if k != "wall_s"} for row in run.read_metrics()] for run in runs]
    assert len(rows[0]) == 2 and rows[0] == rows[1]
    assert sorted(runs[0].checkpoints()) == [1, 2]


def test_a_plugins_shipped_team_evaluates_like_the_built_in_it_copies(
    plugin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    quick = ["--episodes", "1", "--no-progress"]
    output(
        capsys, ["--plugin", str(plugin), "evaluate", "pretrained:mine", *quick, "--json", str(tmp_path / "mine.json")]
    )
    output(capsys, ["evaluate", "pretrained:baseline", *quick, "--json", str(tmp_path / "baseline.json")])
    mine, baseline = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("mine", "baseline"))
    assert mine["team"] == "pretrained:mine" and baseline["team"] == "pretrained:baseline"
    assert mine["episodes"] == 1 and mine["kind"] == "pretrained"
    assert {k: v for k, v in mine.items() if k != "team"} == {k: v for k, v in baseline.items() if k != "team"}


def test_unknown_names_list_the_registered_ones_a_plugins_included(
    plugin: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, err = output(capsys, ["--plugin", str(plugin), "evaluate", "pretrained:nope", "--no-progress"], code=2)
    assert err == (
        "ctma evaluate: error: no shipped team pretrained:nope; shipped teams: pretrained:baseline, "
        "pretrained:mine, pretrained:moonshot\n"
    )
    _, err = output(capsys, ["train", "preset:nope"], code=2)
    assert err.startswith("ctma train: error: unknown preset 'nope'; registered presets: baseline_t1.0_300, ")
    assert err.endswith(", traj_T8_t2.0, tiny_follower\n") and len(err.splitlines()) == 1
    _, err = output(capsys, ["demo", "nope", "--out", "never"], code=2)
    assert err == "ctma demo: error: unknown demo 'nope'; registered demos: crossing, tiny\n"
    _, err = output(capsys, ["reproduce", "--of", "nope", "--out", "never"], code=2)
    assert err == "ctma reproduce: error: unknown reproduction 'nope'; registered reproductions: crossing, echo\n"
    _, err = output(capsys, ["reproduce", "--of", "echo", "--experiments", "baseline", "--out", "never"], code=2)
    assert err == "ctma reproduce: error: unknown experiments ['baseline']; allowed: small, large\n"
    _, err = output(capsys, ["reproduce", "--experiments", "tables", "--out", "never"], code=2)
    assert err == "ctma reproduce: error: unknown experiments ['tables']; allowed: baseline, static, trajectory\n"
    assert not Path("never").exists()


def test_reproduce_runs_a_plugins_reproduction_with_the_commands_options(
    plugin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--plugin", str(plugin), "reproduce", "--of", "echo", "--experiments", "small", "--seeds", "2"]
    out, _ = output(capsys, [*argv, "--seed", "4", "--episodes", "9", "--out", str(tmp_path / "grid"), "--no-progress"])
    asked = json.loads((tmp_path / "grid" / "report.md").read_text())
    assert asked["experiments"] == ["small"] and asked["seeds"] == [4, 5] and asked["episodes"] == 9
    assert asked["backend"] == "local" and asked["progress"] is False and asked["presets"] is None
    assert out.splitlines()[0] == json.dumps(asked, sort_keys=True)


def test_demo_runs_the_named_demo_and_shows_its_teams(
    plugin: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``ctma demo tiny`` runs the plugin's pipeline config and shows its teams; ``ctma demo`` the Crossing's."""
    ran: list[tuple[PipelineConfig, Path, tuple[str, ...]]] = []

    def pipeline(config: PipelineConfig, run_dir: Path, **_: Any) -> dict[str, Any]:
        ran.append((config, run_dir, ()))
        return {"evaluate": None}

    def shown(run_dir: Path, config: PipelineConfig, names: tuple[str, ...]) -> Path:
        ran[-1] = (config, run_dir, names)
        return run_dir

    monkeypatch.setattr("ctma.commands.run.run_pipeline", pipeline)
    monkeypatch.setattr("ctma.commands.demo.show_shipped_teams", shown)
    output(capsys, ["--plugin", str(plugin), "demo", "tiny", "--out", str(tmp_path / "a"), "--no-progress"])
    output(capsys, ["demo", "--out", str(tmp_path / "b"), "--no-progress", "--set", "seed=5"])
    shipped = crossing_data() / "presets" / "demo.yaml"
    assert ran[0] == (load_config(PipelineConfig, plugin.parent / "tiny.yaml"), tmp_path / "a", ("mine",))
    assert ran[0][0].seed == 7
    assert ran[1] == (
        load_config(PipelineConfig, Path(str(shipped)), ["seed=5"]),
        tmp_path / "b",
        ("moonshot", "baseline"),
    )


def test_the_crossings_entries_are_its_package_data() -> None:
    """pretrained:NAME resolves to the Crossing's package data, and the demo is its demo.yaml."""
    from ctma.commands.demo import demo_config_path
    from ctma.teams import load_team, shipped_team_names
    from ctma.teams.loading import team_folder

    assert shipped_team_names() == ["baseline", "moonshot"]
    folder = Path(str(team_folder("baseline")))
    assert folder == Path(str(crossing_data() / "pretrained" / "baseline")) and (folder / "team.json").is_file()
    assert load_team("pretrained:baseline").spec.provenance.preset == "baseline_t1.0_300"
    assert demo_config_path() == Path(str(crossing_data() / "presets" / "demo.yaml"))
    from ctma.teams.showcase import SHOWCASE, default_showcase

    assert default_showcase() == SHOWCASE == ("moonshot", "baseline")  # the old constant reads the registered demo


def test_a_default_game_without_a_demo_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    registry.namespaces()
    monkeypatch.setitem(registry._REGISTRY, registry.DEMO, {})
    _, err = output(capsys, ["demo", "--out", "never"], code=2)
    assert err == (
        "ctma demo: error: no demo is registered for the default game 'crossing-vec-v0': name one "
        "(registered demos: none)\n"
    )
    assert not Path("never").exists()
