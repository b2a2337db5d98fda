"""``ctma run CONFIG.yaml [--out RUN_DIR] [--stop-after STEP]``: run (or resume) the CTMA pipeline."""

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
    add_device_argument(parser)


def add_device_argument(parser: argparse.ArgumentParser) -> None:
    """``--device auto|cpu|cuda`` (where the networks train and act; the engine stays on the CPU)."""
    parser.add_argument("--device", default="cpu",
                        help="where the networks run: auto (a CUDA GPU if there is one), cpu (default) or cuda")


class ConsoleProgress:
    """Prints each step's start and end, and the pipeline's messages, with elapsed time."""

    def __init__(self, stream: Any = None) -> None:
        self.stream = stream or sys.stdout
        self.began = time.perf_counter()

    def _say(self, text: str) -> None:
        print(f"[{time.perf_counter() - self.began:7.1f}s] {text}", file=self.stream, flush=True)

    def on_step_start(self, name: str) -> None:
        self._say(f"step {name}: started")

    def on_step_end(self, name: str, result: dict[str, Any]) -> None:
        self._say(f"step {name}: finished in {result.get('seconds', 0):.1f}s")

    def on_message(self, text: str) -> None:
        self._say(f"  {text}")


def run_pipeline(
    config: Any, out: Path, stop_after: str | None = None, device: str = "cpu"
) -> dict[str, Any]:
    """Run a pipeline config into ``out`` with console progress; print where the report is."""
    from ctma.pipeline import Pipeline

    pipeline = Pipeline(config, out, callbacks=[ConsoleProgress()], device=device)
    results = pipeline.run(stop_after=stop_after)
    if "evaluate" in results:
        evaluation = results["evaluate"]
        print(
            f"{evaluation['team']}: {evaluation['team_crossed']:.2f} crossed, "
            f"{evaluation['team_apples_per_agent']:.2f} apples per agent; temperature baseline: "
            f"{evaluation['baseline_crossed']:.2f} crossed, {evaluation['baseline_apples_per_agent']:.2f} apples "
            "per agent"
        )
        print(f"report: {evaluation['report']}")
    return results


def load_pipeline_config(path: str, overrides: list[str]) -> Any:
    """A PipelineConfig from YAML; a relative ``game.map`` path is taken relative to the YAML file."""
    from ctma.config import apply_override, build, load_yaml
    from ctma.pipeline import PipelineConfig

    data = load_yaml(path)
    game = data.get("game")
    if isinstance(game, dict) and isinstance(game.get("map"), str) and "\n" not in game["map"]:
        beside = Path(path).parent / game["map"]
        if not Path(game["map"]).is_absolute() and beside.is_file():
            game["map"] = str(beside.resolve())
    for item in overrides:
        apply_override(data, item)
    return build(PipelineConfig, data)


def run(args: argparse.Namespace) -> int:
    config = load_pipeline_config(args.config, args.overrides)
    out = Path(args.out) if args.out else Path("runs") / config.name
    run_pipeline(config, out, args.stop_after, device=args.device)
    return 0
