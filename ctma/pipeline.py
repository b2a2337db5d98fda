"""The CTMA pipeline: scouts build sims, followers learn to follow, leaders learn to lead, the strategist learns
to choose — then the team is evaluated on the actual game against the temperature baseline.

Each step is a function of the previous steps' typed results; its own result is stored as an artifact in the
run directory (``steps/<n>_<name>/``, finished when its ``result.json`` exists, written last and atomically),
so :meth:`Pipeline.run` resumes from the last finished step. Steps only see each other's results, never each
other's internals; callbacks (``on_step_start(name)``, ``on_step_end(name, result)``, ``on_message(text)``,
``on_progress(task, done, total, unit, status)``) are the hook for logging and progress bars.

Every step records the fingerprint of the config it depends on (its own section and, through the step before
it, everything upstream) in ``step.json``. Run again with a changed config, the pipeline keeps the steps whose
fingerprint still matches and runs the first changed step and those after it again; a run directory whose
first step was made by another config is refused. The whole config, every role id, variant name and training
setting included, is checked before anything is written, and the run directory is locked while in use.

Run directory::

    RUN/
      pipeline.json          marker (kind, config fingerprint)
      config.yaml            the resolved pipeline config (of the latest run)
      steps/<n>_<name>/step.json   the fingerprint of the config the step was made with
      steps/1_scout/         world_model.json, problem.json, sims.json, result.json
      steps/2_followers/     one training run directory per follower candidate, result.json
      steps/3_leaders/       leaders.json (trained parameters), result.json
      steps/4_strategist/    strategist.json, strategist.md, result.json
      steps/5_evaluate/      baseline/ (training run), eval.json, report.md, curves.png, team.gif, result.json
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, Protocol

from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel, build, dump_yaml
from ctma.io.checkpoint import config_fingerprint
from ctma.io.files import atomic_write_text, remove_orphans
from ctma.io.locks import LOCK_NAME, lock_run_dir
from ctma.io.runs import RunDirError
from ctma.sims.crossing.config import PAPER_CROSSED_REGION, CrossingConfig, Zone

StepName = Literal["scout", "followers", "leaders", "strategist", "evaluate"]
STEP_ORDER: tuple[str, ...] = ("scout", "followers", "leaders", "strategist", "evaluate")
MARKER = "pipeline.json"
STEP_MARKER = "step.json"


class RoleSpec(StrictModel):
    """A role chosen by registry id, with its parameters (the role's own Config fields)."""

    id: str = Field(..., description="the registry id of the role")
    name: str | None = Field(None, description="a name for this candidate (default: the id)")
    params: dict[str, Any] = Field(default_factory=dict, description="the role's config fields")
    train: dict[str, Any] | None = Field(
        None, description="how the pipeline trains a learned role (leaders: CEM settings; strategist: variants)"
    )

    @property
    def label(self) -> str:
        return self.name or self.id


class BaselineConfig(StrictModel):
    """The temperature baseline the team is compared with: the paper's pacifist team in the actual game."""

    episodes: int = Field(300, ge=1)
    steps: int = Field(300, ge=1)
    t0: float = Field(1.0, ge=1.0, le=1000.0)
    lr: float = Field(1e-3, gt=0.0, le=1.0, description="Adam learning rate (give it the followers' for a fair match)")


class PipelineEvaluationConfig(StrictModel):
    """The final evaluation on the actual game (the paper's baseline protocol: 30 episodes x 500 steps)."""

    episodes: int = Field(30, ge=2, le=10_000)
    steps: int = Field(500, ge=1)
    gif: bool = Field(True, description="write a GIF of the team's first evaluation episode")
    gif_every: int = Field(2, ge=1, description="render every n-th step into the GIF")


class PipelineConfig(StrictModel):
    """Everything one pipeline run does; every role is chosen by id and configured here."""

    name: str = Field("ctma", min_length=1)
    seed: int = Field(0, ge=0)
    game: CrossingConfig = Field(default_factory=CrossingConfig, description="the actual game")
    crossed_region: Zone = Field(PAPER_CROSSED_REGION, description="the far region of the crossed metric")
    scout: RoleSpec = Field(default_factory=lambda: RoleSpec(id="drone"))
    followers: list[RoleSpec] = Field(
        default_factory=lambda: [RoleSpec(id="reinforce", name="zone_follower")],
        description="follower candidates, each trained in the scouts' sims",
    )
    leaders: list[RoleSpec] = Field(
        default_factory=lambda: [
            RoleSpec(id="none"),
            RoleSpec(id="goal-straight", name="straight", params={"step_cells": 10, "dwell": 60, "final_dwell": 400}),
            RoleSpec(id="feedback", name="learned", train={}),
        ],
        description="leader candidates (learned ones are trained in the leader sim with followers frozen)",
    )
    strategist: RoleSpec = Field(default_factory=lambda: RoleSpec(id="master-policy", train={}))
    leader_eval_episodes: int = Field(8, ge=1, le=10_000, description="episodes scoring each leader in the sim")
    baseline: BaselineConfig = Field(default_factory=BaselineConfig)
    evaluation: PipelineEvaluationConfig = Field(default_factory=PipelineEvaluationConfig)
    steps: list[StepName] = Field(list(STEP_ORDER), description="the steps to run, in order")

    @field_validator("steps")
    @classmethod
    def _steps_in_order(cls, steps: list[str]) -> list[str]:
        if not steps:
            raise ValueError(f"steps must name at least one step of {list(STEP_ORDER)}")
        positions = [STEP_ORDER.index(s) for s in steps]
        if positions != sorted(positions) or len(set(positions)) != len(positions):
            raise ValueError(f"steps must be in the pipeline's order {list(STEP_ORDER)} without repeats, got {steps}")
        return steps

    @field_validator("followers", "leaders")
    @classmethod
    def _unique_labels(cls, specs: list[RoleSpec]) -> list[RoleSpec]:
        if not specs:
            raise ValueError("at least one candidate is needed")
        labels = [s.label for s in specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"candidate names must be unique, got {labels} (give each a `name`)")
        return specs


class PipelineCallback(Protocol):
    """What a pipeline callback may implement (every method is optional)."""

    def on_step_start(self, name: str) -> None: ...

    def on_step_end(self, name: str, result: dict[str, Any]) -> None: ...

    def on_message(self, text: str) -> None: ...

    def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None: ...


class Pipeline:
    """Runs the four CTMA steps (and the final evaluation) of a :class:`PipelineConfig` in a run directory.

    Args:
        config: The pipeline config (or a mapping of its fields).
        run_dir: Where artifacts go. A new directory, or one written by the same config (then it resumes).
        callbacks: Objects with ``on_step_start`` / ``on_step_end`` / ``on_message`` methods.
        device: Where the learning roles' networks train and act (``"auto"``, ``"cpu"``, ``"cuda"``; see
            :func:`ctma.learn.device.resolve_device`). A runtime choice, not part of the config: a pipeline
            may resume on another device.

    Example:
        >>> pipeline = Pipeline(PipelineConfig(), "runs/ctma")      # doctest: +SKIP
        >>> results = pipeline.run()                               # doctest: +SKIP
    """

    def __init__(
        self,
        config: PipelineConfig | dict[str, Any],
        run_dir: str | Path,
        callbacks: Sequence[Any] = (),
        device: str | Any = "cpu",
    ) -> None:
        from ctma.learn.device import resolve_device

        self.config = config if isinstance(config, PipelineConfig) else build(PipelineConfig, config)
        self.path = Path(run_dir)
        self.callbacks = list(callbacks)
        self.device = resolve_device(device)
        self._check_roles()

    # ------------------------------------------------------------------ public API

    def run(self, stop_after: str | None = None) -> dict[str, dict[str, Any]]:
        """Run the configured steps, skipping those already finished; return every step's result.

        Args:
            stop_after: Stop once this step is finished (the rest can run later: the pipeline resumes).

        Raises:
            ConfigError: If a step needs an artifact of a step that has not run (naming both).
            RunDirError: If the run directory's first step was made by another config, or it is not a pipeline
                run. RunDirInUseError (a RunDirError): if another process is using it.
        """
        if stop_after is not None and stop_after not in self.config.steps:
            raise ConfigError(f"stop_after={stop_after!r} is not one of the configured steps {self.config.steps}")
        # The checks come before anything is written, so a bad request leaves no directory (or lock) behind.
        self._check_run_dir()
        self._check_dependencies()
        with lock_run_dir(self.path):
            return self._run_locked(stop_after)

    def _run_locked(self, stop_after: str | None) -> dict[str, dict[str, Any]]:
        """:meth:`run` once the run directory is checked and locked."""
        self._check_run_dir()  # again, now that no other process can change it
        self._open_run_dir()
        remove_orphans(self.path, skip=("run.json", MARKER))  # nested training runs clean their own
        self._drop_stale_steps()
        fingerprints = self.step_fingerprints()
        results: dict[str, dict[str, Any]] = {}
        for name in STEP_ORDER:
            if self.is_finished(name):
                results[name] = self.result(name)
                if name in self.config.steps:
                    self.message(f"step {name}: already finished in {str(self.path)!r}; using its result")
            if name not in self.config.steps or name in results:
                if name == stop_after:
                    break
                continue
            missing = [dep for dep in _NEEDS[name] if dep not in results]
            if missing:
                raise ConfigError(
                    f"step {name!r} needs the artifacts of step(s) {missing}, which have not run in "
                    f"{str(self.path)!r}; add them to `steps` (order: {list(STEP_ORDER)})"
                )
            self._emit("on_step_start", name)
            began = time.perf_counter()
            self._write_step_marker(name, fingerprints[name])
            result = _run_step(name, self, results)
            result["seconds"] = round(time.perf_counter() - began, 2)
            text = json.dumps(result, indent=2) + "\n"
            atomic_write_text(self.step_dir(name) / "result.json", text)
            # Later steps and callbacks see exactly what a resumed run reads back (lists, not tuples).
            result = json.loads(text)
            results[name] = result
            self._emit("on_step_end", name, result)
            if name == stop_after:
                break
        return results

    def step_dir(self, name: str) -> Path:
        """The artifact directory of step ``name``."""
        return self.path / "steps" / f"{STEP_ORDER.index(name) + 1}_{name}"

    def is_finished(self, name: str) -> bool:
        """Whether step ``name`` has finished for this config (its result is stored, made by the same config)."""
        return (self.step_dir(name) / "result.json").is_file() and self._step_is_current(name)

    def step_fingerprints(self) -> dict[str, str]:
        """Each step's fingerprint: the config sections it reads, chained with the step before it."""
        inputs = self._step_inputs()
        fingerprints, previous = {}, ""
        for name in STEP_ORDER:
            previous = config_fingerprint({"after": previous, "inputs": inputs[name]})
            fingerprints[name] = previous
        return fingerprints

    def result(self, name: str) -> dict[str, Any]:
        """The stored result of a finished step.

        Raises:
            ConfigError: If the step has not finished.
        """
        path = self.step_dir(name) / "result.json"
        if not path.is_file():
            raise ConfigError(f"step {name!r} has no result in {str(self.path)!r} (it has not finished)")
        return json.loads(path.read_text())

    def message(self, text: str) -> None:
        """Send a progress message to the callbacks."""
        self._emit("on_message", text)

    def progress(self, task: str, done: int, total: int, unit: str = "", status: str = "") -> None:
        """Report that ``done`` of ``total`` units of ``task`` are done (for progress bars) to the callbacks."""
        self._emit("on_progress", task, done, total, unit, status)

    # ------------------------------------------------------------------ internals

    def _check_roles(self) -> None:
        """Fail early, before any work, on unknown role ids and invalid role params."""
        from ctma import registry

        checks = [("scout", self.config.scout), ("strategist", self.config.strategist)]
        checks += [("follower", spec) for spec in self.config.followers]
        checks += [("leader", spec) for spec in self.config.leaders]
        from ctma.roles.base import make_role

        for kind, spec in checks:
            if spec.id not in registry.ids(kind):
                raise ConfigError(
                    f"unknown {kind} id {spec.id!r}; registered {kind}s: {', '.join(registry.ids(kind))} (a {kind} "
                    "of your own? load the module that registers it: ctma --plugin MODULE_OR_FILE run ...)"
                )
            # Building a role only validates its params; a typo found here costs nothing, found in step 3 it
            # would cost the steps before it (and a fixed config no longer matches the run directory).
            try:
                make_role(kind, spec.id, spec.params)
            except ConfigError as error:
                raise ConfigError(f"{kind} {spec.label!r}: {error}") from None
        from ctma.pipeline_steps import check_step_configs

        check_step_configs(self.config)

    def _check_run_dir(self) -> bool:
        """Whether the run directory already holds a pipeline run this config may continue; raise if it holds
        anything else (nothing is written)."""
        marker = self.path / MARKER
        if marker.is_file():
            try:
                info = json.loads(marker.read_text())
            except json.JSONDecodeError:
                raise RunDirError(f"{str(marker)!r} is corrupt") from None
            if info.get("kind") != "pipeline":
                raise RunDirError(f"{str(self.path)!r} is not a pipeline run directory")
            if self.step_dir("scout").is_dir() and not self._step_is_current("scout"):
                raise RunDirError(
                    f"{str(self.path)!r} holds a pipeline run of another config (its first step was made with "
                    "another seed, game, scout or strategist); choose a new directory"
                )
            return True
        if self.path.exists() and (
            not self.path.is_dir() or any(p.name != LOCK_NAME for p in self.path.iterdir())
        ):
            raise RunDirError(f"{str(self.path)!r} exists and is not a pipeline run directory; choose a new one")
        return False

    def _step_is_current(self, name: str) -> bool:
        """Whether the artifacts in step ``name``'s directory were made by this config."""
        marker = self.step_dir(name) / STEP_MARKER
        if marker.is_file():
            try:
                return json.loads(marker.read_text()).get("fingerprint") == self.step_fingerprints()[name]
            except json.JSONDecodeError:
                return False
        # A run directory from before per-step fingerprints: its steps are current if the whole config is.
        try:
            info = json.loads((self.path / MARKER).read_text())
        except (OSError, json.JSONDecodeError):
            return False
        return "steps_fingerprinted" not in info and info.get("fingerprint") == config_fingerprint(self._identity())

    def _drop_stale_steps(self) -> None:
        """Remove the artifacts of steps made by another config (the first changed step and all after it)."""
        import shutil

        stale = [n for n in STEP_ORDER if self.step_dir(n).is_dir() and not self._step_is_current(n)]
        if stale:
            self.message(
                f"the config of step(s) {', '.join(stale)} changed since they ran; running them again "
                f"(steps {', '.join(n for n in STEP_ORDER if n not in stale and self.is_finished(n)) or 'none'} "
                "are kept)"
            )
        for name in stale:
            shutil.rmtree(self.step_dir(name))

    def _check_dependencies(self) -> None:
        """Raise, naming them, if a configured step needs steps that neither ran here nor are configured."""
        available = {name for name in STEP_ORDER if self.is_finished(name)}
        for name in STEP_ORDER:
            if name not in self.config.steps or name in available:
                continue
            missing = [dep for dep in _NEEDS[name] if dep not in available]
            if missing:
                raise ConfigError(
                    f"step {name!r} needs the artifacts of step(s) {missing}, which have not run in "
                    f"{str(self.path)!r}; add them to `steps` (order: {list(STEP_ORDER)})"
                )
            available.add(name)

    def _open_run_dir(self) -> None:
        """Write the marker and the config (again when the config changed; finished steps are then kept by
        their fingerprints, so the marker no longer stands for the whole config)."""
        fingerprint = config_fingerprint(self._identity())
        marker = self.path / MARKER
        info = {"kind": "pipeline", "fingerprint": fingerprint, "steps_fingerprinted": True}
        if marker.is_file() and json.loads(marker.read_text()) == info:
            return
        for name in STEP_ORDER:
            # Steps of a directory from before per-step fingerprints get theirs while the old marker is here.
            if self.step_dir(name).is_dir() and self._step_is_current(name):
                if not (self.step_dir(name) / STEP_MARKER).is_file():
                    self._write_step_marker(name, self.step_fingerprints()[name])
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path / "config.yaml", dump_yaml(self.config))
        atomic_write_text(marker, json.dumps(info, indent=2) + "\n")

    def _write_step_marker(self, name: str, fingerprint: str) -> None:
        """Record which config step ``name``'s artifacts come from (written before the step runs)."""
        atomic_write_text(self.step_dir(name) / STEP_MARKER, json.dumps({"fingerprint": fingerprint}) + "\n")

    def _identity(self) -> dict[str, Any]:
        # Which steps run does not change what a step computes, so a run may be resumed with more steps.
        return self.config.model_dump(mode="json", exclude={"steps"})

    def _step_inputs(self) -> dict[str, Any]:
        """The config sections each step reads itself (what earlier steps read comes in through the chain)."""
        config = self._identity()
        strategist = config["strategist"]
        return {
            # The scout step also asks the strategist to perceive the problem (not to train).
            "scout": {k: config[k] for k in ("seed", "game", "scout")}
            | {"perceive": {"id": strategist["id"], "params": strategist["params"]}},
            "followers": {"followers": config["followers"]},
            "leaders": {k: config[k] for k in ("leaders", "leader_eval_episodes")},
            "strategist": {"strategist": strategist},
            "evaluate": {k: config[k] for k in ("name", "baseline", "evaluation", "crossed_region")},
        }

    def _emit(self, method: str, *args: Any) -> None:
        for callback in self.callbacks:
            handler: Callable[..., Any] | None = getattr(callback, method, None)
            if handler is not None:
                handler(*args)


def _run_step(name: str, pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Run step ``name``: ``ctma.pipeline_steps.<name>_step`` (imported lazily: it pulls in torch and the roles)."""
    from ctma import pipeline_steps

    step: Callable[[Pipeline, dict[str, dict[str, Any]]], dict[str, Any]] = getattr(pipeline_steps, f"{name}_step")
    return step(pipeline, results)


# The artifacts each step reads.
_NEEDS: dict[str, tuple[str, ...]] = {
    "scout": (),
    "followers": ("scout",),
    "leaders": ("scout", "followers"),
    "strategist": ("scout", "followers", "leaders"),
    "evaluate": ("scout", "followers", "leaders", "strategist"),
}
