"""Training throughput of ctma.learn against the original's per-agent loop, measured in the same run.

Cases (one line each, ``name: <figure> <unit>``):

* ``train_1run_*`` — one run: 1 env, 10 agents, 300-step episodes (the paper's baseline training episode);
* ``train_8runs_*`` — 8 independent runs sharing one process (8 envs, 80 networks, one batched forward per
  step);
* ``reference_*`` — the original's loop: 10 ``PaperPolicy`` modules with batch-1 forwards, one
  ``torch.optim.Adam`` each, 1 env (:class:`ctma.learn.trainer.PaperLoopTrainer`);
* ``ratio_*`` — agent-steps/s against the reference, episode by episode (the cases are interleaved so that
  they share the machine's load); the medians are reported.

An agent-step is one agent acting in one env step, with its share of the end-of-episode update. Figures are
medians over the timed episodes (after one warm-up episode per case); on a shared machine they are noisy, the
ratios less so. One intra-op thread is the default: the ops are small, so with two threads every op waits for
both cores, and when another process holds one of them each op can stall for a scheduler tick (on a shared
2-core machine two threads were several times slower; on a quiet one they gave up to ~1.5x for 8 runs).

Usage::

    python benchmarks/train_throughput.py            # about 1-2 minutes
    python benchmarks/train_throughput.py --quick    # 100-step episodes, fewer repetitions
    python benchmarks/train_throughput.py --profile  # also print where the time goes
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from ctma.learn.trainer import MultiRunTrainer, PaperLoopTrainer, tune_malloc


def _timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


class _SplitTimer:
    """Times a trainer's update separately from its rollout."""

    def __init__(self, trainer: MultiRunTrainer) -> None:
        self.update = 0.0
        original = trainer._update

        def timed_update(*args):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            result = original(*args)
            self.update = time.perf_counter() - start
            return result

        trainer._update = timed_update  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="100-step episodes, 2 timed repetitions")
    parser.add_argument(
        "--steps", type=int, default=None, help="steps per episode (default 300; --quick 100)"
    )
    parser.add_argument(
        "--reps", type=int, default=None, help="timed episodes per case (default 3; --quick 2)"
    )
    parser.add_argument(
        "--threads", type=int, default=1, help="torch intra-op threads (default 1; see above)"
    )
    parser.add_argument("--runs", type=int, default=8, help="runs sharing the process in the multi-run case")
    parser.add_argument("--profile", action="store_true", help="print a torch.profiler op table per case")
    parser.add_argument(
        "--tune-malloc", action="store_true", help="call ctma.learn.trainer.tune_malloc() first"
    )
    args = parser.parse_args(argv)
    steps = args.steps or (100 if args.quick else 300)
    reps = args.reps or (2 if args.quick else 3)
    torch.set_num_threads(args.threads)
    if args.tune_malloc:
        tune_malloc()
    config = {"t0": 2.0}  # a baseline config; every run follows the paper's hyperparameters
    agents = 10

    one = MultiRunTrainer([0], config, steps=steps, culture="pacifist")
    many = MultiRunTrainer(list(range(args.runs)), config, steps=steps, culture="pacifist")
    reference = PaperLoopTrainer(0, config, steps=steps, culture="pacifist")
    one_split, many_split = _SplitTimer(one), _SplitTimer(many)
    for trainer in (one, many, reference):  # warm-up: first-call costs (kernel selection, allocations)
        trainer.train_episode()

    t_one, t_many, t_ref, u_one, u_many = [], [], [], [], []
    for _ in range(reps):
        t_one.append(_timed(one.train_episode))
        u_one.append(one_split.update)
        t_many.append(_timed(many.train_episode))
        u_many.append(many_split.update)
        t_ref.append(_timed(reference.train_episode))

    def rate(seconds: float, runs: int = 1) -> float:
        return runs * agents * steps / seconds

    med = statistics.median

    def diff(a: list[float], b: list[float]) -> list[float]:
        return [x - y for x, y in zip(a, b, strict=True)]

    def ratio(ref: list[float], ours: list[float], runs: int = 1) -> float:
        return med(runs * r / o for r, o in zip(ref, ours, strict=True))

    lines = [
        ("train_1run_agent_steps_per_s", rate(med(t_one)), "agent-steps/s"),
        (f"train_1run_seconds_per_{steps}step_episode", med(t_one), "s"),
        ("train_1run_rollout_seconds_per_episode", med(diff(t_one, u_one)), "s"),
        ("train_1run_update_seconds_per_episode", med(u_one), "s"),
        (f"train_{args.runs}runs_agent_steps_per_s", rate(med(t_many), args.runs), "agent-steps/s"),
        (f"train_{args.runs}runs_seconds_per_episode", med(t_many), "s"),
        (
            f"train_{args.runs}runs_rollout_seconds_per_episode",
            med(diff(t_many, u_many)),
            "s",
        ),
        (f"train_{args.runs}runs_update_seconds_per_episode", med(u_many), "s"),
        ("reference_agent_steps_per_s", rate(med(t_ref)), "agent-steps/s"),
        (f"reference_seconds_per_{steps}step_episode", med(t_ref), "s"),
        ("ratio_1run_vs_reference", ratio(t_ref, t_one), "x"),
        (f"ratio_{args.runs}runs_vs_reference", ratio(t_ref, t_many, args.runs), "x"),
    ]
    print(
        f"# steps={steps} reps={reps} threads={args.threads} tune_malloc={args.tune_malloc} "
        "(medians; the original on a GPU: ~900 agent-steps/s)"
    )
    for name, value, unit in lines:
        print(f"{name}: {value:.4g} {unit}" if value < 100 else f"{name}: {value:.1f} {unit}")

    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        for label, trainer in (("1run", one), (f"{args.runs}runs", many)):
            with profile(activities=[ProfilerActivity.CPU]) as prof:
                trainer.train_episode()
            print(f"\n# profile of one {label} episode (torch ops, self CPU time)")
            print(
                prof.key_averages().table(
                    sort_by="self_cpu_time_total", row_limit=12, max_name_column_width=36
                )
            )


if __name__ == "__main__":
    main()
