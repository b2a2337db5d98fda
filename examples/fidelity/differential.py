"""Train the paper's temperature baseline (``baseline_t1.0_300``) on one side of the learning-dynamics
differential and write one diagnostics row per episode and seed (JSON lines).

Sides:

* ``ctma`` — ctma's batched trainer with the preset's default numerics;
* ``ctma_plain_norm`` — the same with ``learn.stable_norm=false`` (constant channels computed plainly);
* ``original`` — the original's per-agent maths (:mod:`original_maths`).

Usage (from the repository root; one process per side, seeds of the ctma sides share one batched process)::

    python examples/fidelity/differential.py --side ctma --seeds 100 101 102 103 104 --episodes 1000 \
        --out runs/fidelity
    python examples/fidelity/summarize.py runs/fidelity     # -> docs/results/fidelity/differential.json

Each (side, seed) writes ``<out>/<side>_s<seed>.jsonl`` through a temporary file renamed into place; the ctma
sides rewrite it every ``--save-every`` episodes (so a job stopped early leaves every seed's rows up to its last
save) and save the trainer's state beside it (``<side>.trainer.pt``): started again, a job resumes from there and
reproduces the rows an uninterrupted job writes. A seed whose file holds ``--episodes`` rows is done.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

SIDES = ("ctma", "ctma_plain_norm", "original")
PRESET = "baseline_t1.0_300"


def _write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    os.replace(tmp, path)


def _rows_done(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.exists() else 0


def run_ctma(side: str, seeds: list[int], episodes: int, out: Path, save_every: int) -> None:
    """Train ``seeds`` as runs of one batched trainer; write each seed's rows every ``save_every`` episodes."""
    from ctma.config import build
    from ctma.games.crossing.config import LASER
    from ctma.games.crossing.paper.presets import preset_dict
    from ctma.learn.diagnostics import update_diagnostics
    from ctma.training.config import TrainConfig
    from ctma.training.run import build_trainer

    raw = dict(preset_dict(PRESET))
    raw["learn"] = {**raw["learn"], "stable_norm": side == "ctma"}
    raw["runs"] = [{"seed": s} for s in seeds]
    trainer = build_trainer(build(TrainConfig, raw))
    paths = [out / f"{side}_s{seed}.jsonl" for seed in seeds]
    state_path = out / f"{side}.trainer.pt"
    rows: list[list[dict[str, Any]]] = [[] for _ in seeds]
    if state_path.exists():
        state = torch.load(state_path, weights_only=False)
        if state["seeds"] == seeds:
            trainer.load_state_dict(state["trainer"])
            rows = [[json.loads(line) for line in p.read_text().splitlines()] for p in paths]
            if any(len(r) != trainer.episode for r in rows):
                raise SystemExit(f"{out}: the rows files do not match {state_path.name}; delete both to start over")
    start = time.perf_counter()
    for episode in range(trainer.episode, episodes):
        metrics = trainer.train_episode()
        for r, row in enumerate(update_diagnostics(trainer, metrics, LASER)):
            rows[r].append(row)
        if (episode + 1) % save_every == 0 or episode + 1 == episodes:
            for path, seed_rows in zip(paths, rows, strict=True):
                _write_rows(path, seed_rows)
            tmp = state_path.with_suffix(".tmp")
            torch.save({"seeds": seeds, "trainer": trainer.state_dict()}, tmp)
            os.replace(tmp, state_path)
            print(f"{side}: episode {episode + 1}/{episodes}, {time.perf_counter() - start:.0f} s", flush=True)


def run_original(seeds: list[int], episodes: int, out: Path) -> None:
    """Train each seed with the original's per-agent maths, one after the other."""
    from original_maths import OriginalMathsTrainer

    for seed in seeds:
        trainer = OriginalMathsTrainer(seed)
        rows, start = [], time.perf_counter()
        for episode in range(episodes):
            rows.append(trainer.train_episode())
            if (episode + 1) % 50 == 0:
                print(f"original s{seed}: episode {episode + 1}/{episodes}, {time.perf_counter() - start:.0f} s",
                      flush=True)
        _write_rows(out / f"original_s{seed}.jsonl", rows)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--side", choices=SIDES, required=True)
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--save-every", type=int, default=25, help="ctma sides: episodes between saves")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.save_every < 1:
        parser.error(f"--episodes and --save-every must be >= 1, got {args.episodes} and {args.save_every}")
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    todo = [s for s in args.seeds if _rows_done(args.out / f"{args.side}_s{s}.jsonl") < args.episodes]
    if not todo:
        print(f"{args.side}: every seed's file exists in {args.out}")
        return
    if args.side == "original":
        run_original(todo, args.episodes, args.out)
    else:
        run_ctma(args.side, args.seeds, args.episodes, args.out, args.save_every)  # seeds train together


if __name__ == "__main__":
    main()
