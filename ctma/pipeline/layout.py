"""Where a pipeline run keeps everything: :class:`RunLayout`, the one owner of every artifact path.

Run directory::

    RUN/
      pipeline.json          marker (kind, config fingerprint)
      config.yaml            the resolved pipeline config (of the latest run)
      steps/<n>_<name>/step.json   the fingerprint of the config the step was made with
      steps/1_scout/         world_model.json, problem.json, sims.json, result.json
      steps/2_followers/     one training run directory per follower candidate, result.json
      steps/3_leaders/       leaders.json (registry ids and parameters), result.json
      steps/4_strategist/    strategist.json, report.json, strategist.md, result.json
      steps/5_evaluate/      baseline/ (training run), eval.json, report.md, curves.png, team.gif, result.json

Every file a step wrote is named, with its SHA-256, in the step's ``result.json`` (``artifacts``; the files of a
training run inside a step, not its ``eval/`` or ``tensorboard/``, which ``ctma evaluate`` rewrites), so a missing,
changed or replaced artifact is found (:meth:`RunLayout.damaged_artifact`) and its step runs again instead of
passing as finished.

Artifacts can move: every path an artifact or result holds is stored relative to the run directory
(:meth:`RunLayout.stored`) and joined to wherever the directory is when it is read back
(:meth:`RunLayout.restored`). Paths live under keys named ``run_dir`` (a role parameter naming a training
run, such as :class:`~ctma.roles.followers.ReinforceFollower`'s) or ``report``.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from pydantic import BaseModel

from ctma.config import ConfigError
from ctma.io.files import atomic_write_text, is_orphan
from ctma.io.locks import LOCK_NAME
from ctma.io.runs import MARKER as TRAIN_MARKER
from ctma.io.runs import RunDir, RunDirError
from ctma.pipeline.config import STEP_ORDER

KIND = "pipeline"
STEP_MARKER = "step.json"
PATH_KEYS: frozenset[str] = frozenset({"run_dir", "report"})
"""Keys whose string values are paths: stored relative to the run directory."""

R = TypeVar("R", bound=BaseModel)
_STEP_OWN_FILES = ("result.json", STEP_MARKER)
_REWRITTEN_IN_TRAINING_RUNS = ("eval", "tensorboard")  # ``ctma evaluate`` and TensorBoard write there later


@dataclass
class RunLayout(RunDir):
    """A pipeline run directory: its marker, step directories, artifacts and results."""

    marker_name: ClassVar[str] = "pipeline.json"
    new_run_command: ClassVar[str] = "ctma run"

    def config_identity(self, data: dict[str, Any]) -> dict[str, Any]:
        """What the marker's fingerprint covers: the config without ``steps`` (see ``PipelineConfig.identity``)."""
        return {key: value for key, value in data.items() if key != "steps"}

    def recorded_fingerprints(self, info: dict[str, Any]) -> set[str]:
        return {str(info.get("fingerprint"))}

    def own_paths(self) -> list[Path]:
        """The marker, the config, ``steps/`` and every step directory (checked to stay inside the run)."""
        paths = [self.path / self.marker_name, self.path / "config.yaml", self.path / LOCK_NAME, self.path / "steps"]
        return paths + [self.step_dir(name) for name in STEP_ORDER]

    # ------------------------------------------------------------------ steps

    def step_dir(self, name: str) -> Path:
        """The artifact directory of step ``name``."""
        return self.path / "steps" / f"{STEP_ORDER.index(name) + 1}_{name}"

    def result_path(self, name: str) -> Path:
        """The result of step ``name``, written last: the step is finished when it exists."""
        return self.step_dir(name) / "result.json"

    def read_result(self, name: str, model: type[R]) -> R:
        """The stored result of step ``name``, its paths joined to this directory.

        Raises:
            ConfigError: If the step has no result.
        """
        path = self.result_path(name)
        if not path.is_file():
            raise ConfigError(f"step {name!r} has no result in {str(self.path)!r} (it has not finished)")
        return model.model_validate(self.restored(json.loads(path.read_text())))

    def write_result(self, name: str, result: BaseModel) -> str:
        """Store ``result`` atomically (paths relative to this directory); return the text written."""
        text = json.dumps(self.stored(result.model_dump(mode="json")), indent=2) + "\n"
        atomic_write_text(self.result_path(name), text)
        return text

    # ------------------------------------------------------------------ the artifacts of a step

    def artifact_manifest(self, name: str) -> dict[str, str]:
        """Every artifact file of step ``name`` (relative to its directory, POSIX) with its SHA-256: what the
        step's ``result.json`` records when it finishes."""
        directory = self.step_dir(name)
        return {path.relative_to(directory).as_posix(): _file_sha256(path) for path in self._artifact_files(name)}

    def _artifact_files(self, name: str) -> list[Path]:
        directory = self.step_dir(name)
        found: list[Path] = []
        for root, dirs, files in os.walk(directory):
            here = Path(root)
            if (here / TRAIN_MARKER).is_file():
                dirs[:] = [d for d in dirs if d not in _REWRITTEN_IN_TRAINING_RUNS]
            dirs.sort()
            for file in sorted(files):
                path = here / file
                if here == directory and file in _STEP_OWN_FILES:
                    continue
                if file == LOCK_NAME or is_orphan(path):
                    continue
                found.append(path)
        return found

    def check_artifacts(self, names: tuple[str, ...] = STEP_ORDER) -> None:
        """Raise unless every finished step of ``names`` has its artifacts as its result records them (for a
        reader, such as ``ctma evaluate``; ``ctma run`` reruns a damaged step instead).

        Raises:
            RunDirError: Naming the step, the artifact and the command that reruns it.
        """
        import shlex

        for name in names:
            path = self.result_path(name)
            if not path.is_file():
                continue
            try:
                manifest = json.loads(path.read_text()).get("artifacts")
            except (json.JSONDecodeError, AttributeError):
                manifest = {"result.json": ""}  # an unreadable result: damaged as a whole
            problem = self.damaged_artifact(name, manifest) if isinstance(manifest, dict) else None
            if problem is not None:
                config = shlex.quote(str(self.path / "config.yaml"))
                raise RunDirError(
                    f"{str(self.path)!r}: step {name}: {problem}; `ctma run {config} --out "
                    f"{shlex.quote(str(self.path))}` runs it again"
                )

    def damaged_artifact(self, name: str, manifest: dict[str, str]) -> str | None:
        """What is wrong with step ``name``'s artifacts against the ``manifest`` its result recorded (``None``:
        every file is there, inside the run directory, with its recorded SHA-256)."""
        directory = self.step_dir(name)
        root = self.path.resolve()
        for relative, digest in manifest.items():
            path = directory / relative
            shown = f"{(path.relative_to(self.path)).as_posix()}"
            if not path.resolve().is_relative_to(root):
                return f"its artifact {shown} is a symbolic link out of the run directory"
            if not path.is_file():
                return f"its artifact {shown} is missing"
            if _file_sha256(path) != digest:
                return f"its artifact {shown} was changed or replaced since the step wrote it"
        return None

    def step_fingerprint(self, name: str) -> str | None:
        """The config fingerprint step ``name``'s artifacts were made with (``None``: none recorded)."""
        marker = self.step_dir(name) / STEP_MARKER
        if not marker.is_file():
            return None
        try:
            return str(json.loads(marker.read_text()).get("fingerprint"))
        except (json.JSONDecodeError, AttributeError):
            return ""

    def write_step_fingerprint(self, name: str, fingerprint: str) -> None:
        """Record which config step ``name``'s artifacts come from (written before the step runs)."""
        atomic_write_text(self.step_dir(name) / STEP_MARKER, json.dumps({"fingerprint": fingerprint}) + "\n")

    # ------------------------------------------------------------------ the directory

    def check_usable(self) -> bool:
        """Whether the directory holds a pipeline run already (``False``: it is missing or empty).

        Raises:
            RunDirError: If it exists and holds something else (nothing is written).
        """
        info = self.read_marker()
        if info is not None:
            if info.get("kind") != KIND:
                raise RunDirError(f"{str(self.path)!r} is not a pipeline run directory")
            return True
        if self.path.exists() and (
            not self.path.is_dir() or any(p.name != LOCK_NAME for p in self.path.iterdir())
        ):
            raise RunDirError(
                f"{str(self.path)!r} exists and is not a pipeline run directory; choose a new one"
            )
        return False

    def write_marker(self, fingerprint: str, config_yaml: str) -> None:
        """Write the config and the marker (the marker last), unless they hold these already."""
        info = {"kind": KIND, "fingerprint": fingerprint, "steps_fingerprinted": True}
        if self.read_marker() == info and (self.path / "config.yaml").is_file():
            return
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path / "config.yaml", config_yaml)
        atomic_write_text(self.path / self.marker_name, json.dumps(info, indent=2) + "\n")

    # ------------------------------------------------------------------ artifacts

    @property
    def world_model(self) -> Path:
        return self.step_dir("scout") / "world_model.json"

    @property
    def problem(self) -> Path:
        return self.step_dir("scout") / "problem.json"

    @property
    def sims(self) -> Path:
        return self.step_dir("scout") / "sims.json"

    def follower_run(self, label: str) -> Path:
        """The training run directory of follower candidate ``label``."""
        return self.step_dir("followers") / label

    @property
    def leaders(self) -> Path:
        return self.step_dir("leaders") / "leaders.json"

    @property
    def strategist(self) -> Path:
        return self.step_dir("strategist") / "strategist.json"

    @property
    def strategist_report_json(self) -> Path:
        return self.step_dir("strategist") / "report.json"

    @property
    def strategist_report(self) -> Path:
        return self.step_dir("strategist") / "strategist.md"

    @property
    def baseline_run(self) -> Path:
        return self.step_dir("evaluate") / "baseline"

    @property
    def evaluation(self) -> Path:
        return self.step_dir("evaluate") / "eval.json"

    @property
    def report(self) -> Path:
        return self.step_dir("evaluate") / "report.md"

    @property
    def curves(self) -> Path:
        return self.step_dir("evaluate") / "curves.png"

    @property
    def team_gif(self) -> Path:
        return self.step_dir("evaluate") / "team.gif"

    def write_json(self, path: Path, data: Any) -> None:
        """Write an artifact as JSON atomically, its paths relative to this directory."""
        atomic_write_text(path, json.dumps(self.stored(data), indent=2) + "\n")

    def read_json(self, path: Path) -> Any:
        """An artifact written by :meth:`write_json`, its paths joined to this directory.

        Raises:
            ConfigError: If it is missing (naming the step to run again).
        """
        if not path.is_file():
            raise ConfigError(
                f"artifact {str(path)!r} is missing; `ctma run` with the run's config reruns its step "
                "(or name it: --rerun STEP)"
            )
        return self.restored(json.loads(path.read_text()))

    # ------------------------------------------------------------------ paths that move with the directory

    def stored(self, value: Any) -> Any:
        """``value`` with every path under a :data:`PATH_KEYS` key made relative to this directory."""
        return _map_paths(value, self._relative)

    def restored(self, value: Any) -> Any:
        """``value`` with every relative path under a :data:`PATH_KEYS` key joined to this directory."""
        return _map_paths(value, self._absolute)

    def _relative(self, text: str) -> str:
        path = Path(text)
        root = Path(os.path.abspath(self.path))
        absolute = Path(os.path.abspath(path))
        if not absolute.is_relative_to(root):
            return str(absolute)  # outside the run directory (a user's own trained run): it does not move
        return absolute.relative_to(root).as_posix()

    def _absolute(self, text: str) -> str:
        """A stored path joined to this directory: a relative one must stay inside it (an absolute one is a
        path the config named, such as a user's own trained run, and is checked where it is opened)."""
        path = Path(text)
        if path.is_absolute():
            return text
        joined = self.path / path
        if not Path(os.path.abspath(joined)).is_relative_to(Path(os.path.abspath(self.path))):
            raise ConfigError(
                f"a path stored in {str(self.path)!r} leads out of the run directory ({text!r}); an artifact "
                "was edited: `ctma run` with the run's config reruns its step (or --rerun STEP)"
            )
        return str(joined)


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _map_paths(value: Any, change: Any) -> Any:
    if isinstance(value, dict):
        return {
            key: change(item) if key in PATH_KEYS and isinstance(item, str) else _map_paths(item, change)
            for key, item in value.items()
        }
    if isinstance(value, list):
        return [_map_paths(item, change) for item in value]
    return value
