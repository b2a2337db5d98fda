"""Run directories: the resolved config, per-episode metrics, checkpoints and reports of one training run.

Layout::

    RUN_DIR/
      run.json              marker: ctma version, kind, config fingerprint (a directory without it is not a run)
      config.yaml           the resolved config the run was started with
      metrics.csv           one row per episode (and per run of a multi-run grid)
      checkpoints/          ep000500.safetensors, ...
      eval/                 evaluation reports (JSON and markdown)
      tensorboard/          optional event files

Every file is written atomically, so a run killed at any moment leaves a directory that can be resumed.

Opening a run directory (:meth:`RunDir.open`) checks that it can be trusted: its ``config.yaml`` must have the
config fingerprint ``run.json`` recorded when the run was made (an edited config is refused, with the command
that starts a new run from it), and none of its files or folders may be a symbolic link to somewhere outside the
directory (ctma reads and writes a run's files only inside it).
"""

from __future__ import annotations

import csv
import io
import json
import re
import shlex
import shutil
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from ctma.io.errors import RunDirError
from ctma.io.files import atomic_write_text, remove_orphans
from ctma.io.locks import LOCK_NAME, lock_run_dir

CONFIG_FILE = "config.yaml"
_EXTENDED_FROM = "extended_from"  # ctma.training.extend.EXTENDED_FROM: the fingerprints a run had before

MARKER = "run.json"
_TOP_ENTRIES = (CONFIG_FILE, "metrics.csv", "checkpoints", "eval", "tensorboard", LOCK_NAME)
_CHECKPOINT_RE = re.compile(r"^ep(\d{6,})\.safetensors$")


@dataclass
class RunDir:
    """A run directory on disk (see the module docstring for its layout).

    Attributes:
        marker_name: The marker file that makes a directory a run directory (a subclass for another kind of
            run, such as :class:`ctma.pipeline.RunLayout`, names its own).
    """

    path: Path
    marker_name: ClassVar[str] = MARKER
    new_run_command: ClassVar[str] = "ctma train"
    """The command that starts a new run from a config file (named when an edited config.yaml is refused)."""

    @classmethod
    def check_new(cls, path: str | Path) -> None:
        """Raise unless ``path`` can become a new run directory (missing, or an empty directory).

        Raises:
            RunDirError: If ``path`` exists and is not an empty directory (nothing is overwritten).
        """
        path = Path(path)
        if path.exists() and (not path.is_dir() or any(p.name != LOCK_NAME for p in path.iterdir())):
            hint = "resume it with --resume" if (path / MARKER).is_file() else "or remove it"
            raise RunDirError(f"{str(path)!r} already exists and is not empty; choose a new --out, {hint}")

    @classmethod
    def create(
        cls, path: str | Path, *, kind: str, config_yaml: str, fingerprint: str, existed: bool | None = None
    ) -> RunDir:
        """Create a new run directory (the caller should hold its lock, see :mod:`ctma.io.locks`).

        If writing fails part-way (a full disk, a read-only file system), what was written is removed again:
        the whole directory when it did not exist before (``existed``, default: whether it exists now; pass it
        when taking the lock made the directory).

        Raises:
            RunDirError: If ``path`` exists and is not an empty directory (nothing is overwritten).
        """
        path = Path(path)
        cls.check_new(path)
        from ctma.version import __version__

        existed = path.exists() if existed is None else existed
        try:
            path.mkdir(parents=True, exist_ok=True)
            (path / "checkpoints").mkdir(exist_ok=True)
            atomic_write_text(path / "config.yaml", config_yaml)
            marker = {"ctma_version": __version__, "kind": kind, "fingerprint": fingerprint}
            atomic_write_text(path / MARKER, json.dumps(marker, indent=2) + "\n")
        except BaseException:
            _remove_partial(path, existed)
            raise
        return cls(path)

    @classmethod
    def open(cls, path: str | Path, *, kind: str | None = None) -> RunDir:
        """Open an existing run directory.

        Raises:
            RunDirError: If ``path`` is not a ctma run directory (or is one of another kind).
        """
        path = Path(path)
        info = cls(path).read_marker()
        if info is None:
            raise RunDirError(f"{str(path)!r} is not a ctma run directory (no {cls.marker_name})")
        if kind is not None and info.get("kind") != kind:
            raise RunDirError(f"{str(path)!r} is a {info.get('kind')!r} run, expected a {kind!r} run")
        run = cls(path)
        run.check_contained(run.own_paths())
        run.check_config_file()
        return run

    # ------------------------------------------------------------------ what makes a directory trustworthy

    def own_paths(self) -> list[Path]:
        """The files and folders of the run that ctma reads or writes (checked by :meth:`check_contained`)."""
        paths = [self.path / self.marker_name, *(self.path / name for name in _TOP_ENTRIES)]
        if self.checkpoint_dir.is_dir() and not self.checkpoint_dir.is_symlink():
            paths += sorted(self.checkpoint_dir.iterdir())
        return paths

    def check_contained(self, paths: list[Path]) -> None:
        """Raise unless each of ``paths`` that exists lies inside the run directory once every symbolic link is
        followed (a link inside the directory is fine; one out of it is refused).

        Raises:
            RunDirError: Naming the first path that leads out of the directory.
        """
        root = self.path.resolve()
        for path in paths:
            if (path.exists() or path.is_symlink()) and not path.resolve().is_relative_to(root):
                raise RunDirError(
                    f"{str(path)!r} is a symbolic link out of the run directory {str(self.path)!r} (to "
                    f"{str(path.resolve())!r}); ctma reads and writes a run's files only inside it: replace the "
                    "link with the files themselves"
                )

    def config_identity(self, data: dict[str, Any]) -> dict[str, Any]:
        """The part of the stored config its recorded fingerprint covers (all of it, for a training run)."""
        return data

    def recorded_fingerprints(self, info: dict[str, Any]) -> set[str]:
        """The fingerprints the stored config may have: the run's and (a run that was extended, and killed
        before its config was rewritten) those it had before."""
        earlier = info.get(_EXTENDED_FROM, [])
        return {str(info.get("fingerprint"))} | {
            str(e.get("fingerprint")) for e in earlier if isinstance(earlier, list) and isinstance(e, dict)
        }

    def stored_config_fingerprint(self) -> str | None:
        """The fingerprint of ``config.yaml`` as it is on disk (``None`` when there is none).

        Raises:
            RunDirError: If it is not valid YAML, not a mapping, or holds a duplicate key.
        """
        from ctma.config import ConfigError, load_yaml
        from ctma.io.checkpoint import config_fingerprint

        path = self.path / CONFIG_FILE
        if not path.is_file():
            return None
        try:
            data = load_yaml(path)
        except ConfigError as error:
            raise RunDirError(f"{error}; {self._restart_hint()}") from None
        return config_fingerprint(self.config_identity(data))

    def check_config_file(self, also: str | None = None) -> None:
        """Raise unless ``config.yaml`` is the config the run was made with: its fingerprint must be one
        ``run.json`` records (or ``also``: a fingerprint the caller is about to record).

        Raises:
            RunDirError: For an edited (or missing) ``config.yaml``, saying how to start a new run from it.
        """
        info = self.read_marker() or {}
        found = self.stored_config_fingerprint()
        if found is None:
            raise RunDirError(
                f"{str(self.path)!r} has no {CONFIG_FILE} (the config it was made with); it cannot be read or "
                "resumed: start a new run"
            )
        if found not in self.recorded_fingerprints(info) and found != also:
            raise RunDirError(
                f"{str(self.path / CONFIG_FILE)!r} was edited after the run was made (its fingerprint is {found}, "
                f"the run's is {info.get('fingerprint')}); a run keeps the config it was made with, so "
                f"{self._restart_hint()}"
            )

    def _restart_hint(self) -> str:
        config = self.path / CONFIG_FILE
        command = f"{self.new_run_command} {shlex.quote(str(config))} --out NEW_DIR"
        return f"to use the edited config, start a new run from it: {command}"

    def read_marker(self) -> dict[str, Any] | None:
        """The marker's contents, or ``None`` when there is no marker.

        Raises:
            RunDirError: If the marker is not a JSON object.
        """
        marker = self.path / self.marker_name
        if not marker.is_file():
            return None
        try:
            info = json.loads(marker.read_text())
        except json.JSONDecodeError:
            info = None
        if not isinstance(info, dict):
            raise RunDirError(f"{str(marker)!r} is corrupt")
        return info

    def lock(self) -> AbstractContextManager[Path]:
        """The directory's exclusive lock (see :mod:`ctma.io.locks`): ``with run.lock(): ...``."""

        return lock_run_dir(self.path)

    def remove_orphans(self) -> list[Path]:
        """Delete temporary files left by writers that were killed (call it holding the lock)."""
        return remove_orphans(self.path, skip=(MARKER, "pipeline.json"))

    @property
    def info(self) -> dict[str, Any]:
        """The marker's contents (version, kind, fingerprint)."""
        return json.loads((self.path / self.marker_name).read_text())

    @property
    def config_yaml(self) -> str:
        """The resolved config the run was started with."""
        return (self.path / "config.yaml").read_text()

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    def checkpoint_path(self, episode: int) -> Path:
        """Path of the checkpoint saved after ``episode`` episodes."""
        return self.checkpoint_dir / f"ep{episode:06d}.safetensors"

    def checkpoints(self) -> dict[int, Path]:
        """The saved checkpoints by episode count, in order."""
        found = {}
        if self.checkpoint_dir.is_dir():
            for item in self.checkpoint_dir.iterdir():
                match = _CHECKPOINT_RE.match(item.name)
                if match:
                    found[int(match.group(1))] = item
        return dict(sorted(found.items()))

    def latest_checkpoint(self) -> tuple[int, Path] | None:
        """The checkpoint with the most episodes, or None."""
        checkpoints = self.checkpoints()
        return next(reversed(checkpoints.items())) if checkpoints else None

    # ------------------------------------------------------------------ metrics

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.csv"

    def read_metrics(self) -> list[dict[str, str]]:
        """All metric rows written so far."""
        if not self.metrics_path.is_file():
            return []
        with self.metrics_path.open(newline="") as handle:
            return list(csv.DictReader(handle))

    def write_metrics(self, rows: list[dict[str, Any]]) -> None:
        """Replace the metrics file with ``rows`` (atomically)."""
        if not rows:
            atomic_write_text(self.metrics_path, "")
            return
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.metrics_path, buffer.getvalue())


class MetricsLog:
    """Append-only CSV of per-episode metrics, flushed every row, truncatable to a checkpoint on resume."""

    def __init__(self, run: RunDir, fieldnames: list[str], keep_until_episode: int = 0) -> None:
        """Open the log, keeping only rows whose ``episode`` is below ``keep_until_episode`` (for resume)."""
        self.fieldnames = fieldnames
        kept = [row for row in run.read_metrics() if _episode(row) < keep_until_episode]
        run.write_metrics([{key: row.get(key, "") for key in fieldnames} for row in kept] or [])
        self._handle = run.metrics_path.open("a", newline="")
        self._writer = csv.DictWriter(self._handle, fieldnames=fieldnames, lineterminator="\n")
        if not kept:
            self._writer.writeheader()
        self._handle.flush()

    def append(self, row: dict[str, Any]) -> None:
        """Write one row (values formatted compactly) and flush it."""
        self._writer.writerow({key: _format(row.get(key, "")) for key in self.fieldnames})
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()


def _remove_partial(path: Path, existed: bool) -> None:
    """Undo a run directory's creation: remove it if it was made here, else the files written into it."""
    if not existed:
        shutil.rmtree(path, ignore_errors=True)
        return
    for name in ("config.yaml", MARKER, "checkpoints"):
        item = path / name
        if item.is_dir():
            shutil.rmtree(item, ignore_errors=True)
        else:
            item.unlink(missing_ok=True)


def _episode(row: dict[str, str]) -> int:
    """The row's episode, or a huge number for a row cut short by a kill (so it is dropped)."""
    try:
        return int(row.get("episode") or "")
    except ValueError:
        return 1 << 62


def _format(value: Any) -> Any:
    return f"{value:.6g}" if isinstance(value, float) else value
