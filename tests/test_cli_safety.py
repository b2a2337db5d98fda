"""Faults and bad input as a user meets them on the command line: corrupt checkpoints, bad configs, file system
errors, Ctrl-C, two writers on one run directory, orphaned temporary files, file modes and progress output.

Every case asserts the exit status, the one-line message and that nothing was written, changed or lost.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from ctma.cli import main
from ctma.io.checkpoint import load_checkpoint, save_checkpoint
from ctma.io.runs import RunDir

TINY = {
    "name": "tiny",
    "seed": 3,
    "episodes": 4,
    "steps": 30,
    "checkpoint_every": 2,
    "culture": {"id": "pacifist_follower"},
    "zones": {"kind": "static", "name": "s1"},
    "learn": {"t0": 2.0},
}


def write_config(path: Path, **overrides: object) -> Path:
    path.write_text(yaml.safe_dump({**TINY, **overrides}, sort_keys=False))
    return path


def tree(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` and its bytes."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def ctma(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run the ``ctma`` command line in a fresh process (stdout and stderr are not terminals)."""
    return subprocess.run([sys.executable, "-m", "ctma.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def one_error_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ctma {command}: error: ") and "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 4-episode run (checkpoints 2 and 4); tests copy it before changing anything."""
    root = tmp_path_factory.mktemp("finished")
    out = root / "run"
    assert main(["train", str(write_config(root / "tiny.yaml")), "--out", str(out), "--no-progress"]) == 0
    return out


def copy_run(source: Path, target: Path) -> Path:
    import shutil

    shutil.copytree(source, target)
    return target


# ------------------------------------------------------------------------------------------ checkpoints


def test_a_checkpoint_with_flipped_tensor_bytes_is_refused_naming_the_file_and_the_fix(
    finished_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy_run(finished_run, tmp_path / "run")
    latest = run / "checkpoints" / "ep000004.safetensors"
    data = bytearray(latest.read_bytes())
    data[-100] ^= 0x40  # one bit of one weight, deep in the tensor data
    latest.write_bytes(bytes(data))
    before = tree(run)

    assert main(["evaluate", str(run), "--no-progress"]) == 2
    line = one_error_line(capsys.readouterr().err, "evaluate")
    assert str(latest) in line and "SHA-256" in line and "delete it" in line
    # Resuming a run whose last checkpoint is corrupt is refused in the same way, and nothing changes.
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    assert "does not match the SHA-256" in one_error_line(capsys.readouterr().err, "train")
    assert tree(run) == before
    # The fix the message names works: without the corrupt file the run resumes from episode 2 and ends
    # where the intact run ended.
    latest.unlink()
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    resumed, _ = load_checkpoint(latest)
    intact, _ = load_checkpoint(finished_run / "checkpoints" / "ep000004.safetensors")
    for key, tensor in intact["trainer"]["tensors"].items():
        assert torch.equal(resumed["trainer"]["tensors"][key], tensor), key


def test_checkpoints_written_before_the_digest_still_load(tmp_path: Path) -> None:
    from safetensors.torch import save

    tensors = {"w": torch.arange(6.0).reshape(2, 3)}
    header = {"format": "ctma-checkpoint-v1", "kind": "k", "fingerprint": "f", "state": {"w": {"__tensor__": "w"}}}
    path = tmp_path / "old.safetensors"
    path.write_bytes(save(tensors, metadata={"ctma": json.dumps(header)}))
    state, meta = load_checkpoint(path, kind="k", fingerprint="f")
    assert torch.equal(state["w"], tensors["w"]) and meta["format"] == "ctma-checkpoint-v1"


def test_the_digest_covers_names_and_shapes_not_only_bytes(tmp_path: Path) -> None:
    from ctma.io.checkpoint import checkpoint_digest, tensor_digest

    a = torch.arange(6.0)
    assert tensor_digest({"a": a}) != tensor_digest({"b": a})
    assert tensor_digest({"a": a}) != tensor_digest({"a": a.reshape(2, 3)})
    assert tensor_digest({"a": a}) == tensor_digest({"a": a.clone()})
    save_checkpoint(tmp_path / "c.safetensors", {"a": a, "n": 3}, kind="k")
    from safetensors import safe_open

    with safe_open(str(tmp_path / "c.safetensors"), "pt") as handle:
        header = json.loads(handle.metadata()["ctma"])
    assert load_checkpoint(tmp_path / "c.safetensors")[1]["sha256"] == header["sha256"]
    # The digest covers the tensors and every header value (the state's JSON leaves, kind, file name).
    assert header["sha256"] == checkpoint_digest({"a": a}, header)
    assert checkpoint_digest({"a": a}, {**header, "state": {**header["state"], "n": 4}}) != header["sha256"]
    assert checkpoint_digest({"a": a}, {**header, "file": "d.safetensors"}) != header["sha256"]


# ------------------------------------------------------------------------------------------ configs


@pytest.mark.parametrize("text", ["", "# only a comment\n\n# and another\n", "{}\n"])
def test_an_empty_config_file_is_refused_before_anything_is_written(
    text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "empty.yaml"
    config.write_text(text)
    assert main(["train", str(config), "--out", str(tmp_path / "run")]) == 2
    line = one_error_line(capsys.readouterr().err, "train")
    assert str(config) in line and "is empty" in line
    assert not (tmp_path / "run").exists() and not Path("runs/train").exists()


@pytest.mark.parametrize(
    ("override", "message"),
    [("episodes=true", "episodes: expected an integer, got the boolean true"),
     ("learn.t0=false", "learn.t0: expected a number, got the boolean false"),
     ("tensorboard=1", "tensorboard: expected true or false, got 1"),
     ("crossed_region=[[31, true], [29, 20]]", "crossed_region: expected an integer, got the boolean true")],
)
def test_booleans_and_numbers_are_not_interchangeable(
    override: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", str(write_config(tmp_path / "c.yaml")), "--out", str(out), "--set", override]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_boolean_in_the_config_file_itself_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = write_config(tmp_path / "c.yaml", episodes=True)
    assert main(["train", str(config), "--out", str(tmp_path / "run")]) == 2
    assert "episodes: expected an integer, got the boolean true" in capsys.readouterr().err


def test_a_yaml_syntax_error_names_the_file_and_the_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "broken.yaml"
    config.write_text("name: x\nlearn: {t0: 2.0\nepisodes: 3\n")
    assert main(["train", str(config), "--out", str(tmp_path / "run")]) == 2
    line = one_error_line(capsys.readouterr().err, "train")
    assert f"config file {str(config)!r} is not valid YAML: line " in line and "<unicode string>" not in line
    assert main(["train", str(write_config(tmp_path / "c.yaml")), "--set", "learn={t0: [", "--out",
                 str(tmp_path / "run")]) == 2
    line = one_error_line(capsys.readouterr().err, "train")
    assert "override 'learn={t0: [': the value is not valid YAML" in line
    assert not (tmp_path / "run").exists()


def test_a_bad_registry_id_fails_before_the_run_directory_exists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, out = write_config(tmp_path / "c.yaml"), tmp_path / "run"
    assert main(["train", str(config), "--out", str(out), "--set", "culture.id=nope", "--no-progress"]) == 2
    assert "unknown culture id 'nope'" in one_error_line(capsys.readouterr().err, "train")
    assert not out.exists()
    # So the same --out takes the fixed config at once.
    assert main(["train", str(config), "--out", str(out), "--no-progress"]) == 0


# ------------------------------------------------------------------------------------------ file system errors


def test_an_out_on_a_read_only_file_system_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    read_only = tmp_path / "mnt"
    read_only.mkdir()
    real_mkdir = os.mkdir

    def mkdir(path: str | os.PathLike[str], *args: object, **kwargs: object) -> None:
        if str(path).startswith(str(read_only)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", mkdir)
    out = read_only / "run"
    assert main(["train", str(write_config(tmp_path / "c.yaml")), "--out", str(out), "--no-progress"]) == 1
    line = one_error_line(capsys.readouterr().err, "train")
    assert f"cannot write {str(out)!r}: the file system is read-only [Errno 30]" in line
    assert list(read_only.iterdir()) == []


def test_a_full_disk_during_a_checkpoint_loses_nothing_and_says_how_to_resume(
    finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to tell which file a descriptor writes")
    import ctma.io.files

    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        # The disk fills up exactly while the second checkpoint is written.
        if "ep000004" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(ctma.io.files.os, "fsync", fsync)
    out = tmp_path / "run"
    assert main(["train", str(write_config(tmp_path / "c.yaml")), "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "Traceback" not in "".join(err)
    checkpoint = out / "checkpoints" / "ep000004.safetensors"
    assert err[0] == f"ctma train: error: cannot write {str(checkpoint)!r}: no space left on the device [Errno 28]"
    assert err[1].endswith(f"free some space, then resume with: ctma train --resume {out}")
    # Nothing half-written: no temporary file, no partial checkpoint; the earlier one is intact.
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["ep000002.safetensors"]
    load_checkpoint(out / "checkpoints" / "ep000002.safetensors")
    monkeypatch.undo()
    assert main(["train", "--resume", str(out), "--no-progress"]) == 0
    assert (out / "metrics.csv").read_text() .count("\n") == (finished_run / "metrics.csv").read_text().count("\n")
    resumed, _ = load_checkpoint(checkpoint)
    intact, _ = load_checkpoint(finished_run / "checkpoints" / "ep000004.safetensors")
    for key, tensor in intact["trainer"]["tensors"].items():
        assert torch.equal(resumed["trainer"]["tensors"][key], tensor), key


def test_other_os_errors_are_one_line_with_the_traceback_in_the_runs_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # An errno that is not the user's to fix (here: an I/O error) names the file, keeps its traceback in the run's
    # log file and says how to resume.
    import ctma.io.files

    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        if "ep000004" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        real_fsync(fd)

    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to tell which file a descriptor writes")
    monkeypatch.setattr(ctma.io.files.os, "fsync", fsync)
    out = tmp_path / "run"
    assert main(["train", str(write_config(tmp_path / "c.yaml")), "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    checkpoint = out / "checkpoints" / "ep000004.safetensors"
    assert len(err) == 2 and "Traceback" not in "".join(err)
    assert err[0] == (f"ctma train: error: the operating system failed on {str(checkpoint)!r}: Input/output error "
                      f"[Errno 5] (the traceback: {out / 'ctma-error.log'})")
    assert err[1].endswith(f"fix that, then resume with: ctma train --resume {out}")
    assert "OSError: [Errno 5] Input/output error" in (out / "ctma-error.log").read_text()
    monkeypatch.undo()
    assert main(["train", "--resume", str(out), "--no-progress"]) == 0


def test_evaluate_a_run_index_out_of_range(finished_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = tree(finished_run)
    assert main(["evaluate", str(finished_run), "--run", "5", "--no-progress"]) == 2
    line = one_error_line(capsys.readouterr().err, "evaluate")
    assert "run 5 does not exist" in line and "1 run(s), indices 0..0 (run0)" in line
    assert tree(finished_run) == before


def test_resuming_a_finished_run_says_so(finished_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = tree(finished_run)
    assert main(["train", "--resume", str(finished_run), "--no-progress"]) == 0
    assert "is already finished (4 of 4 episodes); nothing to train" in capsys.readouterr().err
    assert tree(finished_run) == before


# ------------------------------------------------------------------------------------------ Ctrl-C


def test_ctrl_c_prints_where_it_stopped_and_how_to_resume(tmp_path: Path) -> None:
    config, out = write_config(tmp_path / "c.yaml", episodes=2000), tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "ctma.cli", "train", str(config), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not (out / "checkpoints" / "ep000004.safetensors").exists():
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    stopped = [line for line in err.splitlines() if line.startswith("ctma train: interrupted: ")]
    assert len(stopped) == 1 and "of 2000 (last checkpoint: episode " in stopped[0]
    assert f"  resume with: ctma train --resume {out}" in err.splitlines()
    run = RunDir.open(out)
    episode, _ = run.latest_checkpoint()
    assert f"last checkpoint: episode {episode}," in stopped[0]
    assert not [p for p in out.rglob("*.tmp")]


# ------------------------------------------------------------------------------------------ locks and orphans

HOLD_LOCK = """
import sys, time
from ctma.io.locks import lock_run_dir
with lock_run_dir(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(600)
"""


def test_a_second_writer_is_refused_and_a_killed_holder_releases_the_lock(
    finished_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy_run(finished_run, tmp_path / "run")
    (run / "checkpoints" / "ep000004.safetensors").unlink()  # so a resume has work to do
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        before = tree(run)
        assert main(["train", "--resume", str(run), "--no-progress"]) == 2
        line = one_error_line(capsys.readouterr().err, "train")
        assert f"{str(run)!r} is in use by another ctma process" in line
        assert main(["evaluate", str(run), "--no-progress"]) == 2
        assert "is in use by another ctma process" in one_error_line(capsys.readouterr().err, "evaluate")
        assert tree(run) == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # The kernel dropped the killed holder's lock: the run resumes.
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert (run / "checkpoints" / "ep000004.safetensors").is_file()


def test_two_resumes_at_once_one_is_refused(finished_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    config = write_config(tmp_path / "long.yaml", episodes=2000)  # a long way to go: the first is still running
    first = subprocess.Popen([sys.executable, "-m", "ctma.cli", "train", str(config), "--out", str(run),
                              "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not (run / "checkpoints" / "ep000006.safetensors").exists():
            time.sleep(0.05)
        second = ctma("train", "--resume", str(run), "--no-progress")
        assert second.returncode == 2
        assert "is in use by another ctma process" in one_error_line(second.stderr, "train")
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()


def test_resume_removes_temporary_files_of_killed_writers(finished_run: Path, tmp_path: Path) -> None:
    run = copy_run(finished_run, tmp_path / "run")
    (run / "checkpoints" / "ep000004.safetensors").unlink()
    orphans = [run / "checkpoints" / ".ep000004.safetensors.k2x_9q0a.tmp", run / ".metrics.csv.abcdefgh.tmp"]
    for orphan in orphans:
        orphan.write_bytes(b"")
    keep = run / "notes.tmp"  # not a name the atomic writer makes: the user's file stays
    keep.write_text("mine")
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert not any(orphan.exists() for orphan in orphans)
    assert keep.read_text() == "mine"


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_written_files_follow_the_umask(umask: int, mode: int, tmp_path: Path) -> None:
    script = (
        "import os, sys\n"
        f"os.umask({umask})\n"
        "from ctma.io.files import atomic_write_text\n"
        "from ctma.io.checkpoint import save_checkpoint\n"
        "import torch\n"
        "atomic_write_text(sys.argv[1] + '/a.txt', 'x')\n"
        "save_checkpoint(sys.argv[1] + '/c.safetensors', {'w': torch.zeros(2)}, kind='k')\n"
    )
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], check=True)
    for name in ("a.txt", "c.safetensors"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, name


# ------------------------------------------------------------------------------------------ progress


def test_progress_in_a_log_is_plain_lines_and_no_progress_is_silent(tmp_path: Path) -> None:
    config = write_config(tmp_path / "c.yaml")
    done = ctma("train", str(config), "--out", str(tmp_path / "run"))
    assert done.returncode == 0, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines[0] == "train tiny: 0/4 episodes, started"
    assert lines[-1].startswith("train tiny: 4/4 episodes in ") and "crossed EMA" in lines[-1]
    assert "\x1b[" not in done.stderr  # no terminal control codes in a log
    evaluated = ctma("evaluate", str(tmp_path / "run"), "--episodes", "2")
    assert evaluated.returncode == 0, evaluated.stderr
    progress = evaluated.stderr.strip().splitlines()
    assert progress[0].startswith("evaluate tiny/run0@4: 0/") and progress[0].endswith(" steps, started")
    assert progress[-1].startswith("evaluate tiny/run0@4: ") and " steps in " in progress[-1]
    assert evaluated.stdout.startswith("### tiny/run0@4")  # the report itself goes to standard output
    quiet = ctma("train", str(config), "--out", str(tmp_path / "quiet"), "--no-progress")
    assert quiet.returncode == 0 and quiet.stderr == ""


# ------------------------------------------------------------------------------------------ render


def test_render_checks_it_can_write_before_playing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import ctma.eval.episodes

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the episode was played although the output cannot be written")

    monkeypatch.setattr(ctma.eval.episodes, "record_episode", never)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = blocker / "crossing.gif"
    assert main(["render", "--out", str(out)]) == 1
    line = one_error_line(capsys.readouterr().err, "render")
    assert line == f"ctma render: error: cannot use {str(out)!r}: a part of the path is not a directory [Errno 20]"

    read_only = tmp_path / "mnt"
    read_only.mkdir()
    real_mkdir = os.mkdir

    def mkdir(path: str | os.PathLike[str], *args: object, **kwargs: object) -> None:
        if str(path).startswith(str(read_only)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", mkdir)
    out = read_only / "videos" / "crossing.gif"
    assert main(["render", "--out", str(out)]) == 1
    assert f"cannot write {str(out)!r}: the file system is read-only [Errno 30]" in capsys.readouterr().err
    assert list(read_only.iterdir()) == []


def test_a_plugin_registering_a_taken_id_is_named_with_the_fix_and_nothing_is_written(tmp_path: Path) -> None:
    plugin = tmp_path / "dup_culture.py"
    plugin.write_text(
        "from ctma.cultures import Culture, register_culture\n\n\n"
        "class Mine(Culture):\n"
        "    def reward(self, events, env_rewards):\n"
        "        return env_rewards * 0\n\n\n"
        "register_culture('pacifist', Mine)\n"
    )
    out = tmp_path / "run"
    config = Path(__file__).resolve().parents[1] / "examples" / "second_game.yaml"
    result = ctma("--plugin", str(plugin), "run", str(config), "--out", str(out))
    assert result.returncode == 2
    line = one_error_line(result.stderr, "run")
    assert str(plugin) in line and "'pacifist' is already registered" in line and "override=True" in line
    assert not out.exists()
