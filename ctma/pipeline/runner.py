""":class:`Pipeline`: runs the steps of a config in a run directory, resuming from the last finished one.

Every step records the fingerprint of the config it depends on (its own sections and, through the step before
it, everything upstream) in ``step.json``. Run again with a changed config, the pipeline keeps the steps whose
fingerprint still matches and runs the first changed step and those after it again; a run directory whose
first step was made by another config is refused. Every finished step's ``result.json`` names the files it
wrote with their SHA-256: a missing, changed or replaced one makes the pipeline say so and run that step and
those after it again (``rerun`` asks for that by name). A run directory whose ``config.yaml`` was edited, or
that links out of itself, is refused. The whole config, every role id, training setting and
variant name included, is checked before anything is written, and the run directory is locked while in use.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from ctma.config import ConfigError, coerce, dump_yaml
from ctma.io.checkpoint import config_fingerprint
from ctma.io.files import remove_orphans
from ctma.io.locks import lock_run_dir
from ctma.io.runs import RunDirError
from ctma.pipeline.config import STEP_ORDER, PipelineConfig
from ctma.pipeline.layout import RunLayout
from ctma.pipeline.plan import make_plan
from ctma.pipeline.results import StepResult

if TYPE_CHECKING:  # steps import the runner's neighbours; the runner imports them lazily
    from ctma.pipeline.steps import Step


class PipelineCallback(Protocol):
    """What a pipeline callback may implement (every method is optional)."""

    def on_step_start(self, name: str) -> None: ...

    def on_step_end(self, name: str, result: StepResult) -> None: ...

    def on_message(self, text: str) -> None: ...

    def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None: ...


class Pipeline:
    """Runs the four CTMA steps (and the final evaluation) of a :class:`PipelineConfig` in a run directory.

    Args:
        config: The pipeline config (or a mapping of its fields).
        run_dir: Where artifacts go. A new directory, or one written by the same config (then it resumes).
        callbacks: Objects with ``on_step_start`` / ``on_step_end`` / ``on_message`` / ``on_progress``.
        device: Where the learning roles' networks train and act (``"auto"``, ``"cpu"``, ``"cuda"``; see
            :func:`ctma.learn.device.resolve_device`). A runtime choice, not part of the config: a pipeline
            may resume on another device.

    Raises:
        ConfigError: If the config is invalid anywhere (an unknown role id, a bad role parameter or ``train``
            key), before anything is written.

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

        self.config = coerce(PipelineConfig, config, what="the pipeline config")
        self.layout = RunLayout(Path(run_dir))
        self.callbacks = list(callbacks)
        self.device = resolve_device(device)
        self.plan = make_plan(self.config)
        self._fingerprints: dict[bool, dict[str, str]] = {}  # by `legacy`: the config is fixed, so are they

    @property
    def path(self) -> Path:
        """The run directory."""
        return self.layout.path

    # ------------------------------------------------------------------ public API

    def run(self, stop_after: str | None = None, rerun: str | None = None) -> dict[str, StepResult]:
        """Run the configured steps, skipping those already finished; return every step's result.

        Args:
            stop_after: Stop once this step is finished (the rest can run later: the pipeline resumes).
            rerun: Run this step and those after it again even though they finished (their artifacts are
                removed first).

        Raises:
            ConfigError: If a step needs an artifact of a step that has not run (naming both).
            RunDirError: If the run directory's first step was made by another config, or it is not a pipeline
                run. RunDirInUseError (a RunDirError): if another process is using it.
        """
        if stop_after is not None and stop_after not in self.config.steps:
            raise ConfigError(
                f"stop_after={stop_after!r} is not one of the configured steps {self.config.steps}"
            )
        if rerun is not None and rerun not in self.config.steps:
            raise ConfigError(f"rerun={rerun!r} is not one of the configured steps {self.config.steps}")
        # The checks come before anything is written, so a bad request leaves no directory (or lock) behind.
        self._check_run_dir()
        if rerun is None:
            self._check_dependencies()
        with lock_run_dir(self.path):
            return self._run_locked(stop_after, rerun)

    def step_dir(self, name: str) -> Path:
        """The artifact directory of step ``name``."""
        return self.layout.step_dir(name)

    def is_finished(self, name: str) -> bool:
        """Whether step ``name`` has finished for this config (its result is stored, made by this config)."""
        return self.layout.result_path(name).is_file() and self._step_is_current(name)

    def step_fingerprints(self, legacy: bool = False) -> dict[str, str]:
        """Each step's fingerprint: the config sections it reads, chained with the step before it (``legacy``:
        as run directories made by an earlier ctma recorded them, :data:`~ctma.pipeline.steps.LEGACY_READS`)."""
        from ctma.pipeline.steps import LEGACY_READS, STEPS

        if legacy not in self._fingerprints:
            identity = self.config.identity()
            fingerprints, previous = {}, ""
            for step in STEPS:
                reads = LEGACY_READS.get(step.name, step.reads) if legacy else step.reads
                previous = config_fingerprint({"after": previous, "inputs": reads(identity)})
                fingerprints[step.name] = previous
            self._fingerprints[legacy] = fingerprints
        return dict(self._fingerprints[legacy])

    def result(self, name: str) -> StepResult:
        """The stored result of a finished step (its model, e.g. :class:`~ctma.pipeline.results.ScoutResult`).

        Raises:
            ConfigError: If the step has not finished.
        """
        from ctma.pipeline.steps import STEPS

        step = next(s for s in STEPS if s.name == name)
        return self.layout.read_result(name, step.result)

    def message(self, text: str) -> None:
        """Send a progress message to the callbacks."""
        self._emit("on_message", text)

    def progress(self, task: str, done: int, total: int, unit: str = "", status: str = "") -> None:
        """Tell the callbacks that ``done`` of ``total`` units of ``task`` are done (for progress bars)."""
        self._emit("on_progress", task, done, total, unit, status)

    # ------------------------------------------------------------------ internals

    def _run_locked(self, stop_after: str | None, rerun: str | None = None) -> dict[str, StepResult]:
        """:meth:`run` once the run directory is checked and locked."""
        from ctma.pipeline.steps import STEPS, Messages, StepContext

        self._check_run_dir()  # again, now that no other process can change it
        self._open_run_dir()
        remove_orphans(self.path, skip=("run.json", self.layout.marker_name))  # nested runs clean their own
        self._drop_stale_steps()
        self._drop_damaged_steps(rerun)
        self._check_dependencies()
        fingerprints = self.step_fingerprints()
        context = StepContext(
            config=self.config,
            plan=self.plan,
            layout=self.layout,
            device=self.device,
            messages=Messages(self.message, self.progress),
        )
        for step in STEPS:
            name = step.name
            if self.is_finished(name):
                context.results[name] = self.result(name)
                if name in self.config.steps:
                    self.message(f"step {name}: already finished in {str(self.path)!r}; using its result")
            if name not in self.config.steps or name in context.results:
                if name == stop_after:
                    break
                continue
            missing = [dep for dep in step.needs if dep not in context.results]
            if missing:
                raise ConfigError(
                    f"step {name!r} needs the artifacts of step(s) {missing}, which have not run in "
                    f"{str(self.path)!r}; add them to `steps` (order: {list(STEP_ORDER)})"
                )
            self._emit("on_step_start", name)
            began = time.perf_counter()
            self.layout.write_step_fingerprint(name, fingerprints[name])
            result = step.run(context)
            result.seconds = round(time.perf_counter() - began, 2)
            result.artifacts = self.layout.artifact_manifest(name)
            self.layout.write_result(name, result)
            # Later steps and callbacks see exactly what a resumed run reads back.
            result = self.result(name)
            context.results[name] = result
            self._emit("on_step_end", name, result)
            if name == stop_after:
                break
        return dict(context.results)

    def _check_run_dir(self) -> bool:
        """Whether the run directory already holds a pipeline run this config may continue; raise if it holds
        anything else (nothing is written)."""
        if not self.layout.check_usable():
            return False
        self.layout.check_contained(self.layout.own_paths())
        # This config's own fingerprint stands too: a run killed while writing config.yaml and the marker.
        self.layout.check_config_file(also=self._fingerprint())
        if self.step_dir("scout").is_dir() and not self._step_is_current("scout"):
            raise RunDirError(
                f"{str(self.path)!r} holds a pipeline run of another config (its first step was made with "
                "another seed, game, scout or strategist perception); choose a new directory"
            )
        return True

    def _step_is_current(self, name: str) -> bool:
        """Whether the artifacts in step ``name``'s directory were made by this config."""
        recorded = self.layout.step_fingerprint(name)
        if recorded is not None:
            # A fingerprint an earlier ctma recorded for this config stands too (rewritten on opening the run).
            return recorded in (self.step_fingerprints()[name], self.step_fingerprints(legacy=True)[name])
        # A run directory from before per-step fingerprints: its steps are current if the whole config is.
        try:
            info = self.layout.read_marker() or {}
        except RunDirError:
            return False
        return "steps_fingerprinted" not in info and info.get("fingerprint") == self._fingerprint()

    def _fingerprint(self) -> str:
        return config_fingerprint(self.config.identity())

    def _drop_stale_steps(self) -> None:
        """Remove the artifacts of steps made by another config (the first changed step and all after it),
        except those a step can continue (:attr:`Step.reusable`, e.g. follower runs whose config is unchanged)."""
        from ctma.pipeline.steps import STEPS

        stale = [n for n in STEP_ORDER if self.step_dir(n).is_dir() and not self._step_is_current(n)]
        if stale:
            kept = ", ".join(n for n in STEP_ORDER if n not in stale and self.is_finished(n)) or "none"
            self.message(
                f"the config of step(s) {', '.join(stale)} changed since they ran; running them again "
                f"(steps {kept} "
                "are kept)"
            )
        for step in STEPS:
            if step.name in stale:
                self._drop_step(step, stale)

    def _drop_damaged_steps(self, rerun: str | None) -> None:
        """Remove the first finished step whose artifacts are missing, changed or replaced (or ``rerun``) and
        every step after it, saying so, so that they run again; record the artifacts of steps finished before
        results named them (a run directory of an earlier ctma: upgraded as it is)."""
        first: str | None = rerun
        if rerun is not None:
            self.message(f"step {rerun}: running it again as asked (and the steps after it)")
        for name in STEP_ORDER:
            if first is not None:
                break
            if not self.is_finished(name):
                continue
            result = self.result(name)
            if result.artifacts is None:
                result.artifacts = self.layout.artifact_manifest(name)
                self.layout.write_result(name, result)
                continue
            problem = self.layout.damaged_artifact(name, result.artifacts)
            if problem is not None:
                self.message(f"step {name}: {problem}; running step {name} again (and the steps after it)")
                first = name
        if first is None:
            return
        from ctma.pipeline.steps import STEPS

        for step in STEPS[STEP_ORDER.index(first):]:
            directory = self.step_dir(step.name)
            if directory.is_symlink():
                directory.unlink()
            elif directory.is_dir():
                self._remove_step(step, self._kept(step))

    def _kept(self, step: Step) -> list[Path]:
        """What of a step that runs again is kept however it came to (:attr:`Step.kept`), saying so."""
        kept = [] if step.kept is None else step.kept(self.config, self.layout)
        for path in kept:
            self.message(f"step {step.name}: keeping {path.name} in {str(path)!r} (unchanged for this config)")
        return kept

    def _remove_step(self, step: Step, keep: list[Path]) -> None:
        """Remove a step's directory but the paths in ``keep``; its marker and result go first, so the step
        stays unfinished until it runs again."""
        directory = self.step_dir(step.name)
        if not keep:
            shutil.rmtree(directory)
            return
        for child in directory.iterdir():
            if child.is_file() or child.is_symlink():
                child.unlink()
        for child in directory.iterdir():
            if child not in keep:
                shutil.rmtree(child)

    def _drop_step(self, step: Step, stale: list[str]) -> None:
        """Remove one stale step's artifacts but what it can continue (only when the steps it reads are
        current: their artifacts are what it continues from)."""
        reusable = [] if step.reusable is None or set(step.needs) & set(stale) else step.reusable(
            self.config, self.layout
        )
        for path in reusable:
            self.message(f"step {step.name}: {path.name} continues from its run in {str(path)!r}")
        kept = [path for path in self._kept(step) if path not in reusable]
        self._remove_step(step, reusable + kept)

    def _check_dependencies(self) -> None:
        """Raise, naming them, if a configured step needs steps that neither ran here nor are configured."""
        from ctma.pipeline.steps import STEPS

        available = {name for name in STEP_ORDER if self.is_finished(name)}
        for step in STEPS:
            if step.name not in self.config.steps or step.name in available:
                continue
            missing = [dep for dep in step.needs if dep not in available]
            if missing:
                raise ConfigError(
                    f"step {step.name!r} needs the artifacts of step(s) {missing}, which have not run in "
                    f"{str(self.path)!r}; add them to `steps` (order: {list(STEP_ORDER)})"
                )
            available.add(step.name)

    def _open_run_dir(self) -> None:
        """Write the marker and the config (again when the config changed; finished steps are then kept by
        their fingerprints, so the marker no longer stands for the whole config)."""
        current, legacy = self.step_fingerprints(), self.step_fingerprints(legacy=True)
        for name in STEP_ORDER:
            if not self.step_dir(name).is_dir():
                continue
            recorded = self.layout.step_fingerprint(name)
            # Steps of a directory from before per-step fingerprints get theirs while the old marker is here;
            # steps fingerprinted as an earlier ctma did get today's.
            if (recorded is None and self._step_is_current(name)) or (recorded == legacy[name] != current[name]):
                self.layout.write_step_fingerprint(name, current[name])
        self.layout.write_marker(self._fingerprint(), dump_yaml(self.config))

    def _emit(self, method: str, *args: Any) -> None:
        for callback in self.callbacks:
            handler: Callable[..., Any] | None = getattr(callback, method, None)
            if handler is not None:
                handler(*args)
