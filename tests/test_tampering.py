"""Tampering and faults one layer out, as a careless or hostile user tries them on the command line.

Each attempt asserts the exit status, the one line that explains it, that nothing was written outside the run
directory (or at all, where the attempt is refused), and that the correct command still works afterwards.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ctma.cli import main
from ctma.config import dump_yaml, load_config
from ctma.io.checkpoint import load_checkpoint
from ctma.pipeline import PipelineConfig

TINY_TRAIN = {
    "name": "tiny",
    "seed": 3,
    "episodes": 4,
    "steps": 30,
    "checkpoint_every": 2,
    "culture": {"id": "pacifist_follower"},
    "zones": {"kind": "static", "name": "s1"},
    "learn": {"t0": 2.0},
}
PRETRAINED = Path(__file__).resolve().parents[1] / "ctma" / "games" / "crossing" / "pretrained"


def tree(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` and its bytes."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def one_line(err: str, command: str) -> str:
    """The one error line a refused command printed (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"ctma {command}: error"), err
    return lines[0]


def ctma(*args: str, timeout: float = 300, **kwargs: object) -> subprocess.CompletedProcess[str]:
    """The ``ctma`` command line in a fresh process."""
    return subprocess.run([sys.executable, "-m", "ctma.cli", *args], capture_output=True, text=True,
                          timeout=timeout, **kwargs)  # type: ignore[call-overload]


def write_train_config(path: Path, **overrides: object) -> Path:
    path.write_text(yaml.safe_dump({**TINY_TRAIN, **overrides}, sort_keys=False))
    return path


def tiny_pipeline_yaml(path: Path, *extra: str) -> Path:
    """The demo pipeline at the tiny budget of tests/test_pipeline.py, as a YAML file for ``ctma run``."""
    from ctma.commands.demo import demo_config_path
    from tests.test_pipeline import TINY

    path.write_text(dump_yaml(load_config(PipelineConfig, demo_config_path(), [*TINY, *extra])))
    return path


@pytest.fixture(scope="module")
def train_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 4-episode training run (checkpoints 2 and 4); tests copy it before changing anything."""
    root = tmp_path_factory.mktemp("train")
    assert main(["train", str(write_train_config(root / "tiny.yaml")), "--out", str(root / "run"),
                 "--no-progress"]) == 0
    return root / "run"


@pytest.fixture(scope="module")
def pipeline_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(the tiny pipeline's config, a finished run of it, another run, of another strategist setting, stopped
    after step 4)."""
    root = tmp_path_factory.mktemp("pipeline")
    config = tiny_pipeline_yaml(root / "tiny.yaml")
    assert main(["run", str(config), "--out", str(root / "run"), "--no-progress"]) == 0
    fewer_pairs = "strategist.train.pairs=[[none, zone_follower], [T8, zone_follower]]"
    assert main(["run", str(config), "--set", fewer_pairs, "--out", str(root / "other"), "--stop-after",
                 "strategist", "--no-progress"]) == 0
    return config, root / "run", root / "other"


def copy(source: Path, target: Path) -> Path:
    shutil.copytree(source, target, symlinks=True)
    return target


def edit_one_digit(path: Path, after: bytes) -> None:
    """Change the first digit after ``after`` in the file to another digit (the file keeps its length)."""
    data = bytearray(path.read_bytes())
    start = data.index(after)
    where = next(i for i in range(start, len(data)) if chr(data[i]).isdigit())
    data[where] = ord("7") if data[where] != ord("7") else ord("3")
    path.write_bytes(bytes(data))


# ------------------------------------------------------------------------------------------ 1. checkpoints


@pytest.mark.parametrize("field", [b"rng_states", b"episode\\\""], ids=["rng-state", "episode-counter"])
def test_an_edited_digit_in_a_checkpoint_header_is_refused_and_resume_from_the_one_before_works(
    field: bytes, train_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy(train_run, tmp_path / "run")
    latest = run / "checkpoints" / "ep000004.safetensors"
    size = latest.stat().st_size
    edit_one_digit(latest, field)
    assert latest.stat().st_size == size
    before = tree(tmp_path)
    for command in (["train", "--resume", str(run)], ["evaluate", str(run)]):
        assert main([*command, "--no-progress"]) == 2
        line = one_line(capsys.readouterr().err, command[0])
        assert str(latest) in line and "does not match the SHA-256" in line and "delete it" in line
    assert tree(tmp_path) == before
    # The fix the line names: without it the run resumes from episode 2 and ends as the untouched run did.
    latest.unlink()
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    resumed, _ = load_checkpoint(latest)
    intact, _ = load_checkpoint(train_run / "checkpoints" / "ep000004.safetensors")
    assert resumed["trainer"]["meta"] == intact["trainer"]["meta"]
    assert (run / "metrics.csv").read_text().count("\n") == (train_run / "metrics.csv").read_text().count("\n")


def test_a_checkpoint_copied_over_another_is_refused_by_evaluate_and_by_resume(
    train_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy(train_run, tmp_path / "run")
    checkpoints = run / "checkpoints"
    shutil.copy(checkpoints / "ep000004.safetensors", checkpoints / "ep000002.safetensors")
    before = tree(tmp_path)
    assert main(["evaluate", str(run), "--checkpoint", "2", "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "ep000002.safetensors" in line and "was saved as 'ep000004.safetensors'" in line
    # The same the other way round: the latest checkpoint holding episode 2's state is not resumed from.
    shutil.copy(train_run / "checkpoints" / "ep000002.safetensors", checkpoints / "ep000004.safetensors")
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    assert "was saved as 'ep000002.safetensors'" in one_line(capsys.readouterr().err, "train")
    assert tree(tmp_path) != before and not (run / "eval").exists()  # only the test's own copy changed
    # Given back their own files, both commands work.
    for name in ("ep000002.safetensors", "ep000004.safetensors"):
        shutil.copy(train_run / "checkpoints" / name, checkpoints / name)
    assert main(["evaluate", str(run), "--checkpoint", "2", "--episodes", "2", "--no-progress"]) == 0


def test_a_checkpoint_of_another_run_copied_in_is_refused(
    train_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    other = tmp_path / "other"
    assert main(["train", str(write_train_config(tmp_path / "other.yaml", seed=4)), "--out", str(other),
                 "--no-progress"]) == 0
    run = copy(train_run, tmp_path / "run")
    shutil.copy(other / "checkpoints" / "ep000004.safetensors", run / "checkpoints" / "ep000004.safetensors")
    before = tree(run)
    for command in (["evaluate", str(run)], ["train", "--resume", str(run)]):
        assert main([*command, "--no-progress"]) == 2
        assert "comes from another configuration" in one_line(capsys.readouterr().err, command[0])
    assert tree(run) == before
    shutil.copy(train_run / "checkpoints" / "ep000004.safetensors", run / "checkpoints" / "ep000004.safetensors")
    assert main(["evaluate", str(run), "--episodes", "2", "--no-progress"]) == 0


def test_an_edited_config_yaml_is_refused_and_the_named_command_starts_a_new_run(
    train_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy(train_run, tmp_path / "run")
    config = run / "config.yaml"
    config.write_text(config.read_text().replace("seed: 3\n", "seed: 7\n", 1))
    before = tree(tmp_path)
    for command in (["evaluate", str(run)], ["train", "--resume", str(run)],
                    ["evaluate", str(run), "--json", str(tmp_path / "team.json")]):
        assert main([*command, "--no-progress"]) == 2
        line = one_line(capsys.readouterr().err, command[0])
        assert f"{str(config)!r} was edited after the run was made" in line
        assert line.endswith(f"start a new run from it: ctma train {config} --out NEW_DIR")
    assert tree(tmp_path) == before
    assert main(["train", str(config), "--out", str(tmp_path / "new"), "--no-progress"]) == 0
    assert "seed: 7" in (tmp_path / "new" / "config.yaml").read_text()


def test_a_symlinked_checkpoints_directory_is_refused_and_receives_nothing(
    train_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy(train_run, tmp_path / "run")
    elsewhere = tmp_path / "elsewhere"
    (run / "checkpoints").rename(elsewhere)
    (elsewhere / "ep000004.safetensors").unlink()  # a resume would write it again
    (run / "checkpoints").symlink_to(elsewhere)
    before = tree(elsewhere)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "train")
    assert "is a symbolic link out of the run directory" in line and str(run / "checkpoints") in line
    assert tree(elsewhere) == before
    (run / "checkpoints").unlink()
    shutil.copytree(elsewhere, run / "checkpoints")
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert (run / "checkpoints" / "ep000004.safetensors").is_file()


# ------------------------------------------------------------------------------------------ 1. teams


def team_copy(tmp_path: Path, name: str = "baseline") -> Path:
    return copy(PRETRAINED / name, tmp_path / name)


def rewrite_team_json(team: Path, change: dict[str, object], *, rehash: bool) -> None:
    """Change top-level values of ``team.json`` (``rehash``: and its own digest with them, as a careful forger)."""
    from ctma.teams.spec import spec_digest

    data = json.loads((team / "team.json").read_text())
    data.update(change)
    if rehash:
        data["sha256"] = spec_digest(data)
    (team / "team.json").write_text(json.dumps(data, indent=2) + "\n")


def test_an_edited_team_json_value_is_refused_and_the_team_as_exported_still_evaluates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    team = team_copy(tmp_path)
    pristine = team_copy(tmp_path / "pristine")
    rewrite_team_json(team, {"temperature": 5.0}, rehash=False)
    before = tree(tmp_path)
    assert main(["evaluate", str(team), "--episodes", "2", "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "team.json does not match its own sha256" in line and "export the team again" in line
    assert tree(tmp_path) == before
    out = tmp_path / "row.json"
    assert main(["evaluate", str(pristine), "--episodes", "2", "--json", str(out), "--no-progress"]) == 0
    assert json.loads(out.read_text())["episodes"] == 2


@pytest.mark.parametrize("file", ["../../../../../../etc/passwd", "/etc/passwd", "sub/networks.safetensors"])
def test_a_tensor_file_outside_the_team_directory_is_refused_before_it_is_read(
    file: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    team = team_copy(tmp_path)
    networks = json.loads((team / "team.json").read_text())["networks"]
    rewrite_team_json(team, {"networks": {**networks, "file": file}}, rehash=True)
    assert main(["evaluate", str(team), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "networks.file" in line and "is not a safe name (it holds a path separator)" in line
    assert "SHA-256" not in line  # the file was not opened: no digest of it is shown


def test_a_tensor_file_symlinked_in_from_elsewhere_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    team = team_copy(tmp_path)
    foreign = tmp_path / "foreign.safetensors"
    (team / "networks.safetensors").rename(foreign)
    (team / "networks.safetensors").symlink_to(foreign)  # the same bytes, so its digest matches
    assert main(["evaluate", str(team), "--no-progress"]) == 2
    assert "is a symbolic link out of the team directory" in one_line(capsys.readouterr().err, "evaluate")


def test_a_team_json_of_the_earlier_format_is_refused_until_it_is_upgraded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ctma.teams import upgrade_team_dir

    team = team_copy(tmp_path)
    data = json.loads((team / "team.json").read_text())
    data.pop("sha256")
    (team / "team.json").write_text(json.dumps({**data, "format": "ctma-team-v1"}, indent=2) + "\n")
    assert main(["evaluate", str(team), "--episodes", "2", "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "earlier format 'ctma-team-v1'" in line and "upgrade_team_dir" in line
    upgrade_team_dir(team)
    assert (team / "team.json").read_bytes() == (PRETRAINED / "baseline" / "team.json").read_bytes()


# ------------------------------------------------------------------------------------------ 2. names and paths


@pytest.mark.parametrize(
    "name", ["../../../escaped", "/tmp/escaped", "a/b", "new\nline", ".", "..", "x" * 300],
    ids=["dotdot", "absolute", "separator", "newline", "dot", "dotdot-alone", "300-chars"],
)
def test_an_unsafe_role_name_is_refused_before_anything_is_written(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tiny_pipeline_yaml(tmp_path / "tiny.yaml")
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    before = tree(tmp_path)
    assert main(["run", str(config), "--set", f"followers.0.name={json.dumps(name)}", "--out", "run",
                 "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "run")
    assert "followers.0.name:" in line and "is not a safe name" in line
    assert tree(tmp_path) == before and not Path("/tmp/escaped").exists()
    assert main(["run", str(config), "--set", "followers.0.name=zone_follower", "--out", "run", "--stop-after",
                 "scout", "--no-progress"]) == 0


def test_a_run_name_that_would_leave_runs_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    config = write_train_config(tmp_path / "tiny.yaml", name="../../escaped")
    assert main(["train", str(config), "--no-progress"]) == 2
    assert "is not a safe name" in one_line(capsys.readouterr().err, "train")
    pipeline = tiny_pipeline_yaml(tmp_path / "pipe.yaml")
    assert main(["run", str(pipeline), "--set", "name=../escaped", "--no-progress"]) == 2
    assert "name: '../escaped' is not a safe name" in one_line(capsys.readouterr().err, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.yaml", "tiny.yaml"]


def test_a_path_stored_in_an_artifact_that_leads_out_is_refused(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ctma.pipeline import RunLayout

    _, finished, _ = pipeline_runs
    run = copy(finished, tmp_path / "run")
    layout = RunLayout(run)
    with pytest.raises(Exception, match="leads out of the run directory"):
        layout.restored({"run_dir": "../../elsewhere"})
    assert layout.restored({"run_dir": "steps/2_followers/zone_follower"})["run_dir"] == str(
        run / "steps/2_followers/zone_follower")


# ------------------------------------------------------------------------------------------ 3. artifacts


def test_a_deleted_artifact_reruns_its_step_and_the_steps_after_it(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, finished, _ = pipeline_runs
    run = copy(finished, tmp_path / "run")
    (run / "steps" / "3_leaders" / "leaders.json").unlink()
    assert main(["evaluate", str(run), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "step leaders: its artifact steps/3_leaders/leaders.json is missing" in line
    assert f"ctma run {run / 'config.yaml'} --out {run}" in line
    assert main(["run", str(config), "--out", str(run), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "step leaders: its artifact steps/3_leaders/leaders.json is missing; running step leaders again" in out
    assert re.findall(r"step (\w+): started", out) == ["leaders", "strategist", "evaluate"]
    for artifact in ("3_leaders/leaders.json", "4_strategist/strategist.json", "5_evaluate/eval.json"):
        assert (run / "steps" / artifact).read_bytes() == (finished / "steps" / artifact).read_bytes(), artifact


def test_an_edited_digit_in_a_follower_checkpoint_of_a_pipeline_reruns_the_followers(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, finished, _ = pipeline_runs
    run = copy(finished, tmp_path / "run")
    checkpoint = sorted((run / "steps" / "2_followers" / "zone_follower" / "checkpoints").iterdir())[-1]
    edit_one_digit(checkpoint, b"rng_states")
    assert main(["evaluate", str(run), "--no-progress"]) == 2
    assert "step followers: its artifact steps/2_followers/zone_follower/checkpoints/" in one_line(
        capsys.readouterr().err, "evaluate")
    assert main(["run", str(config), "--out", str(run), "--no-progress"]) == 0
    assert re.findall(r"step (\w+): started", capsys.readouterr().out) == [
        "followers", "leaders", "strategist", "evaluate"]
    for artifact in ("4_strategist/strategist.json", "5_evaluate/eval.json", "5_evaluate/report.md"):
        assert (run / "steps" / artifact).read_bytes() == (finished / "steps" / artifact).read_bytes(), artifact


def test_another_runs_strategist_copied_or_linked_in_is_refused_and_run_again(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, finished, other = pipeline_runs
    foreign = other / "steps" / "4_strategist" / "strategist.json"
    assert foreign.read_bytes() != (finished / "steps" / "4_strategist" / "strategist.json").read_bytes()
    copied = copy(finished, tmp_path / "copied")
    shutil.copy(foreign, copied / "steps" / "4_strategist" / "strategist.json")
    linked = copy(finished, tmp_path / "linked")
    (linked / "steps" / "4_strategist" / "strategist.json").unlink()
    (linked / "steps" / "4_strategist" / "strategist.json").symlink_to(foreign)
    for run, problem in ((copied, "was changed or replaced"), (linked, "is a symbolic link out of the run")):
        assert main(["evaluate", str(run), "--no-progress"]) == 2
        assert f"step strategist: its artifact steps/4_strategist/strategist.json {problem}" in one_line(
            capsys.readouterr().err, "evaluate")
    assert main(["run", str(config), "--out", str(copied), "--no-progress"]) == 0
    assert re.findall(r"step (\w+): started", capsys.readouterr().out) == ["strategist", "evaluate"]
    evaluation = "steps/5_evaluate/eval.json"
    assert (copied / evaluation).read_bytes() == (finished / evaluation).read_bytes()


def test_rerun_runs_a_finished_step_again_and_an_edited_pipeline_config_is_refused(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, finished, _ = pipeline_runs
    run = copy(finished, tmp_path / "run")
    assert main(["run", str(config), "--out", str(run), "--rerun", "evaluate", "--no-progress"]) == 0
    assert re.findall(r"step (\w+): started", capsys.readouterr().out) == ["evaluate"]
    assert (run / "steps/5_evaluate/eval.json").read_bytes() == (finished / "steps/5_evaluate/eval.json").read_bytes()
    stored = run / "config.yaml"
    stored.write_text(stored.read_text().replace("seed: 0\n", "seed: 7\n", 1))
    before = tree(run)
    assert main(["evaluate", str(run), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "evaluate")
    assert "was edited after the run was made" in line and f"ctma run {stored} --out NEW_DIR" in line
    assert tree(run) == before


# ------------------------------------------------------------------------------------------ 4. config strictness


def test_a_duplicate_yaml_key_is_refused_naming_both_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "dup.yaml"
    config.write_text("name: tiny\nseed: 0\nepisodes: 4\nseed: 7\n")
    assert main(["train", str(config), "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "train")
    assert "duplicate key 'seed' (first on line 2, again on line 4" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dup.yaml"]


def test_yaml_nested_500_deep_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "deep.yaml"
    config.write_text("name: " + "[" * 500 + "]" * 500 + "\n")
    assert main(["train", str(config), "--no-progress"]) == 2
    assert "nested deeper than 64 levels" in one_line(capsys.readouterr().err, "train")


@pytest.mark.parametrize("region", ["[[100, 100], [5, 5]]", "[[-1, 0], [5, 5]]", "[[31, 0], [30, 20]]"])
def test_a_crossed_region_off_the_map_is_refused_by_train_and_run(
    region: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    train = write_train_config(tmp_path / "tiny.yaml")
    assert main(["train", str(train), "--set", f"crossed_region={region}", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    assert "crossed_region" in one_line(capsys.readouterr().err, "train")
    pipeline = tiny_pipeline_yaml(tmp_path / "pipe.yaml")
    assert main(["run", str(pipeline), "--set", f"crossed_region={region}", "--out", str(tmp_path / "p"),
                 "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "run")
    assert "crossed_region" in line and "is outside the 60x20 map" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.yaml", "tiny.yaml"]


@pytest.mark.parametrize(
    ("override", "named"),
    [("evaluation.steps=2000000", "evaluation.steps"), ("strategist.train.variants=0", "strategist.train.variants"),
     ("strategist.train.variants=100000", "strategist.train.variants"),
     ("strategist.train.held_out=0", "strategist.train.held_out")],
)
def test_counts_out_of_bounds_are_refused_naming_the_key_before_step_1(
    override: str, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pipeline = tiny_pipeline_yaml(tmp_path / "pipe.yaml")
    began = time.perf_counter()
    assert main(["run", str(pipeline), "--set", override, "--out", str(tmp_path / "p"), "--no-progress"]) == 2
    assert time.perf_counter() - began < 30  # refused at once, not after drawing 100000 variant maps
    assert named in one_line(capsys.readouterr().err, "run")
    assert not (tmp_path / "p").exists()


# ------------------------------------------------------------------------------------------ 5. one line for faults


@pytest.mark.parametrize(("args", "env", "shown"), [
    (["--threads", "100000"], {}, "--threads must be 1.."),
    (["--threads", "0"], {}, "--threads must be 1.."),
    ([], {"CTMA_NUM_THREADS": "abc"}, "CTMA_NUM_THREADS must be an integer 1.."),
])
def test_thread_counts_are_bounded_before_torch_sees_them(args: list[str], env: dict[str, str], shown: str) -> None:
    result = ctma(*args, "presets", env={**os.environ, **env})
    assert result.returncode == 2
    assert shown in one_line(result.stderr, "presets")
    assert ctma("--threads", "1", "presets").returncode == 0


def test_render_refuses_more_frames_than_memory_holds_before_drawing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.gif"
    began = time.perf_counter()
    assert main(["render", "--steps", "2000000", "--out", str(out)]) == 2
    assert time.perf_counter() - began < 10
    line = one_line(capsys.readouterr().err, "render")
    assert "--steps 2000000" in line and "over the 2 GiB allowed" in line
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_writing_the_gif_names_the_file_and_leaves_none(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ctma.io.video as video

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as the image writer raises it: no file name

    monkeypatch.setattr(video, "_write_gif", full)
    out = tmp_path / "x.gif"
    assert main(["render", "--steps", "20", "--out", str(out)]) == 1
    line = one_line(capsys.readouterr().err, "render")
    assert line == f"ctma render: error: cannot write {str(out)!r}: no space left on the device [Errno 28]"
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    assert main(["render", "--steps", "20", "--out", str(out)]) == 0 and out.stat().st_size > 0


def test_a_full_disk_while_a_pipeline_writes_its_gif_names_it_and_the_run_resumes(
    pipeline_runs: tuple[Path, Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import ctma.io.video as video

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    config, finished, _ = pipeline_runs
    run = copy(finished, tmp_path / "run")
    monkeypatch.setattr(video, "_write_gif", full)
    assert main(["run", str(config), "--out", str(run), "--rerun", "evaluate", "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    gif = run / "steps" / "5_evaluate" / "team.gif"
    assert len(err) == 2 and "Traceback" not in "".join(err)
    assert err[0] == f"ctma run: error: cannot write {str(gif)!r}: no space left on the device [Errno 28]"
    assert "free some space, then resume with: ctma run" in err[1] and "--rerun" not in err[1]
    assert not (run / "steps" / "5_evaluate" / "result.json").exists() and not gif.exists()
    monkeypatch.undo()
    assert main(["run", str(config), "--out", str(run), "--no-progress"]) == 0
    evaluation = "steps/5_evaluate/eval.json"
    assert (run / evaluation).read_bytes() == (finished / evaluation).read_bytes() and gif.stat().st_size > 0


def test_the_file_size_limit_names_the_file_and_the_resume_command(
    train_run: Path, tmp_path: Path
) -> None:
    import resource

    config = write_train_config(tmp_path / "tiny.yaml")
    run = tmp_path / "run"
    limit = (train_run / "checkpoints" / "ep000002.safetensors").stat().st_size // 2

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = ctma("train", str(config), "--out", str(run), "--no-progress", preexec_fn=small_files)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 2 and "Traceback" not in result.stderr, result.stderr
    assert lines[0] == (f"ctma train: error: cannot write {str(run / 'checkpoints' / 'ep000002.safetensors')!r}: "
                        "the file is larger than the file size limit allows (ulimit -f) [Errno 27]")
    assert lines[1].endswith(f"raise the file size limit (ulimit -f), then resume with: ctma train --resume {run}")
    assert list((run / "checkpoints").iterdir()) == []  # no half-written checkpoint
    assert ctma("train", "--resume", str(run), "--no-progress").returncode == 0
    resumed, _ = load_checkpoint(run / "checkpoints" / "ep000004.safetensors")
    intact, _ = load_checkpoint(train_run / "checkpoints" / "ep000004.safetensors")
    assert resumed["trainer"]["meta"] == intact["trainer"]["meta"]


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_end_a_run_like_ctrl_c(signum: int, status: int, tmp_path: Path) -> None:
    config = write_train_config(tmp_path / "long.yaml", episodes=2000)
    run = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "ctma.cli", "train", str(config), "--out", str(run),
                                "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not (run / "checkpoints" / "ep000002.safetensors").exists():
            time.sleep(0.05)
        process.send_signal(signum)
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == status, err
    name = signal.Signals(signum).name
    assert f"ctma train: terminated by {name}: {str(run)!r} stopped after episode" in err
    assert f"resume with: ctma train --resume {run}" in err and "Traceback" not in err
    assert ctma("evaluate", str(run), "--episodes", "2", "--no-progress").returncode == 0


def _die_in_the_worker(**task: object) -> None:
    """A grid task whose worker process is killed (as the kernel's OOM killer would)."""
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_killed_grid_worker_is_one_line_with_the_traceback_in_a_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ctma.experiments.reproduce as reproduce

    monkeypatch.setattr(reproduce, "run_group", _die_in_the_worker)
    out = tmp_path / "grid"
    status = main(["reproduce", "--presets", "baseline_t1.0_300", "baseline_t1.5_300", "--episodes", "2",
                   "--checkpoint-every", "2", "--jobs", "2", "--out", str(out), "--no-progress"])
    assert status == 1
    line = one_line(capsys.readouterr().err, "reproduce")
    # Both presets train as one group (one task); its worker was killed.
    assert ("error: 1 of 1 tasks failed (first: baseline_t1.0_300+baseline_t1.5_300: BrokenProcessPool: A process "
            "in the process pool was terminated abruptly") in line
    assert "running the same command again resumes the failed ones" in line
    log = Path(re.search(r"tracebacks: ([^)]+)\)", line).group(1))  # type: ignore[union-attr]
    assert log.is_file() and "BrokenProcessPool" in log.read_text()
    log.unlink(missing_ok=True)


def test_an_unreachable_ray_address_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ray = pytest.importorskip("ray")

    def unreachable(*args: object, **kwargs: object) -> None:
        raise ConnectionError("Could not find any running Ray instance at 10.255.255.1:6379")

    monkeypatch.setattr(ray, "init", unreachable)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    out = tmp_path / "grid"
    assert main(["reproduce", "--presets", "baseline_t1.0_300", "--episodes", "2", "--backend", "ray",
                 "--address", "10.255.255.1:6379", "--out", str(out), "--no-progress"]) == 2
    line = one_line(capsys.readouterr().err, "reproduce")
    assert "cannot reach the Ray cluster at '10.255.255.1:6379' (ConnectionError: Could not find" in line
    assert "ray start --head" in line


def test_a_plugins_own_exception_is_reported_as_the_plugins_with_its_location(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = tmp_path / "my_roles.py"
    plugin.write_text("SETTINGS = {}\n\n\ndef configure():\n    return SETTINGS['missing']\n\n\nconfigure()\n")
    assert main(["--plugin", str(plugin), "presets"]) == 1
    line = one_line(capsys.readouterr().err, "presets")
    assert line.startswith("ctma presets: error in a plugin: KeyError: 'missing' (")
    assert f"{plugin.resolve()}, line 5, in configure" in line
    log = Path(re.search(r"the traceback: ([^)]+)\)", line).group(1))  # type: ignore[union-attr]
    assert "KeyError: 'missing'" in log.read_text()
    log.unlink()
    # A plugin that is fine loads, and the command runs.
    plugin.write_text("SETTINGS = {'missing': 1}\n")
    assert main(["--plugin", str(plugin), "presets"]) == 0


def test_a_plugins_exception_while_ctma_calls_it_is_the_plugins_too(tmp_path: Path) -> None:
    plugin = tmp_path / "my_culture.py"
    plugin.write_text(
        "from ctma import registry\n\n\ndef broken(**params):\n    return {}['weights']\n\n\n"
        "registry.register('culture', 'broken', broken)\n"
    )
    config = write_train_config(tmp_path / "tiny.yaml")
    run = tmp_path / "run"
    result = ctma("--plugin", str(plugin), "train", str(config), "--set", "culture.id=broken", "--out", str(run),
                  "--no-progress")
    assert result.returncode == 1
    line = one_line(result.stderr, "train")
    assert line.startswith("ctma train: error in a plugin: KeyError: 'weights' (")
    assert f"{plugin.resolve()}, line 5, in broken" in line and not run.exists()
    Path(re.search(r"the traceback: ([^)]+)\)", line).group(1)).unlink()  # type: ignore[union-attr]
    assert ctma("--plugin", str(plugin), "train", str(config), "--out", str(run), "--no-progress").returncode == 0
