"""``ctma run CONFIG.yaml [--out RUN_DIR] [--stop-after STEP] [--rerun STEP]``: run (or resume) the CTMA pipeline."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

NAME = "run"
HELP = "run the four-step CTMA pipeline of a YAML config (resumes a run directory from its last finished step)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="a pipeline YAML config")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set seed=3")
    parser.add_argument("--out", help="the run directory (default: runs/<name>)")
    parser.add_argument("--stop-after", choices=["scout", "followers", "leaders", "strategist", "evaluate"],
                        help="stop once this step is finished")
    parser.add_argument("--rerun", choices=["scout", "followers", "leaders", "strategist", "evaluate"],
                        metavar="STEP",
                        help="run this finished step and those after it again (a missing or damaged artifact "
                             "reruns its step by itself)")
    add_progress_argument(parser)
    add_device_argument(parser)


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress bars (step and message lines are still printed)."""
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bars (in a log, progress is one line per 30 s and task)")


def add_device_argument(parser: argparse.ArgumentParser) -> None:
    """``--device auto|cpu|cuda`` (where the networks train and act; the engine stays on the CPU)."""
    parser.add_argument("--device", default="cpu",
                        help="where the networks run: auto (a CUDA GPU if there is one), cpu (default) or cuda")


class ConsoleProgress:
    """Prints each step's start and end and the pipeline's messages with the elapsed time, and shows the steps'
    work (episodes, generations, games) as progress bars with ETA (see :mod:`ctma.progress`).

    Args:
        stream: Where step and message lines go (default: standard output).
        progress: Show progress bars (on standard error); False for ``--no-progress``.
        steps: The number of configured steps, shown as ``step 2/5``.
    """

    def __init__(self, stream: Any = None, *, progress: bool = True, steps: int | None = None) -> None:
        from ctma.progress import ProgressDisplay

        self.stream = stream or sys.stdout
        self.began = time.perf_counter()
        self.steps = steps
        self._started = 0
        self.display = ProgressDisplay(progress)
        self._tasks: set[str] = set()

    def _say(self, text: str) -> None:
        line = f"[{time.perf_counter() - self.began:7.1f}s] {text}"
        if self.stream is sys.stdout:
            self.display.log(line)  # above the bars when both are the terminal
        else:
            print(line, file=self.stream, flush=True)

    def on_step_start(self, name: str) -> None:
        self._started += 1
        count = f" ({self._started}/{self.steps} to run)" if self.steps else ""
        self._say(f"step {name}: started{count}")

    def on_step_end(self, name: str, result: Any) -> None:
        for task in list(self._tasks):
            self.display.finish(task)
        self._tasks.clear()
        self._say(f"step {name}: finished in {result.seconds:.1f}s")

    def on_message(self, text: str) -> None:
        self._say(f"  {text}")

    def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None:
        if task not in self._tasks:
            self._tasks.add(task)
            self.display.start(task, total, task, completed=max(done - 1, 0), unit=unit)
        self.display.update(task, done, status)
        if done >= total:
            self._tasks.discard(task)

    def close(self) -> None:
        """Stop the progress bars."""
        self.display.close()


def run_pipeline(
    config: Any,
    out: Path,
    stop_after: str | None = None,
    device: str = "cpu",
    progress: bool = True,
    rerun: str | None = None,
) -> dict[str, Any]:
    """Run a pipeline config into ``out`` with console progress (``rerun``: that step and those after it again);
    print where the report is."""
    from ctma.pipeline import Pipeline

    console = ConsoleProgress(progress=progress, steps=len(config.steps))
    pipeline = Pipeline(config, out, callbacks=[console], device=device)
    try:
        results = pipeline.run(stop_after=stop_after, rerun=rerun)
    finally:
        console.close()
    if "evaluate" in results:
        from ctma.report import success_words

        evaluation = results["evaluate"]
        success = success_words(config)[0].name  # the game's metric ("crossed" for the Crossing)
        print(
            f"{evaluation.team}: {evaluation.team_crossed:.2f} {success}, "
            f"{evaluation.team_apples_per_agent:.2f} apples per agent; temperature baseline: "
            f"{evaluation.baseline_crossed:.2f} {success}, {evaluation.baseline_apples_per_agent:.2f} apples "
            "per agent"
        )
        print(f"report: {evaluation.report}")
    return results


def load_pipeline_config(path: str, overrides: list[str]) -> Any:
    """A PipelineConfig from YAML with ``key=value`` overrides (:func:`ctma.config.load_config`).

    A ``game.map`` that names a map file (relative to the YAML file, else to the working directory) is read into
    the config as map text: the run directory's ``config.yaml`` then holds the whole game, and an edit of the map
    file is a changed config (its fingerprint changes), not a silent one.
    """
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    return load_config(PipelineConfig, path, overrides)


def run(args: argparse.Namespace) -> int:
    config = load_pipeline_config(args.config, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / config.name
    args.run_dir = out
    run_pipeline(config, out, args.stop_after, device=args.device, progress=not args.no_progress,
                 rerun=getattr(args, "rerun", None))
    return 0


def resume_hint(args: argparse.Namespace) -> tuple[str | None, str] | None:
    """Which steps an interrupted pipeline finished, and the command that resumes it: the same command line
    (a pipeline run directory resumes from its last finished step; see :mod:`ctma.cli`)."""
    from ctma.cli import command_line
    from ctma.pipeline import RunLayout

    out = getattr(args, "run_dir", None)
    if out is None or not (out / RunLayout.marker_name).is_file():
        return None
    return pipeline_progress(out), command_line(_without_rerun(args))


def _without_rerun(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` without ``--rerun STEP``: resuming continues the steps it reran, it does not rerun them again."""
    argv, kept = list(getattr(args, "argv", [])), []
    while argv:
        item = argv.pop(0)
        if item == "--rerun":
            if argv:
                argv.pop(0)
            continue
        if not item.startswith("--rerun="):
            kept.append(item)
    return argparse.Namespace(**{**vars(args), "argv": kept})


def pipeline_progress(out: Path) -> str:
    """``steps finished in OUT: scout, followers (next: leaders)``, read from the run directory."""
    from ctma.pipeline import STEP_ORDER, RunLayout

    layout = RunLayout(out)
    finished = [name for name in STEP_ORDER if layout.result_path(name).is_file()]
    following = next((n for n in STEP_ORDER if n not in finished), None)
    done = ", ".join(finished) if finished else "none"
    return f"steps finished in {str(out)!r}: {done}" + (f" (stopped in: {following})" if following else "")
