"""Training and evaluation throughput of ctma.learn against the original's per-agent loop, in the same run.

Cases (one line each, ``name: <figure> <unit>``):

* ``train_1run_*`` — one run: 1 env, 10 agents, 300-step episodes (the paper's baseline training episode);
* ``train_8runs_*`` — 8 independent runs sharing one process (8 envs, 80 networks, one batched forward per
  step), with both exact savings of tagged agents (all-zero observations): the rollout sends only the agents
  that see something through the networks (``learn.skip_tagged_forward``), the update evaluates each agent's
  all-zero observation once (``learn.dedup_tagged``);
* ``train_8runs_full_rollout_*`` — the same 8 runs with ``learn.skip_tagged_forward=false`` (every agent
  through its network at every step);
* ``train_8runs_plain_update_*`` — the same 8 runs with ``learn.dedup_tagged=false`` (every sample evaluated
  in the update);
* ``train_8runs_unique_views_*`` — the same 8 runs with ``learn.dedup_observations=true`` (every repeated view
  of an agent evaluated once in the update, not only the all-zero one; off by default);
* ``reference_*`` — the original's loop: 10 ``PaperPolicy`` modules with batch-1 forwards, one
  ``torch.optim.Adam`` each, 1 env (:class:`ctma.learn.trainer.PaperLoopTrainer`);
* ``ratio_*`` — agent-steps/s against the reference, episode by episode (the cases are interleaved so that
  they share the machine's load); the medians are reported;
* ``eval_traj_T8_*`` — the evaluation of one ``traj_T8_t1.5`` follower checkpoint: 8 trajectories x 30
  episodes x 500 steps (the paper's protocol; 30 envs per trajectory in one batch);
* ``*_cuda`` — the same cases with the networks on a CUDA GPU (the engine stays on the CPU), when torch sees
  one.

An agent-step is one agent acting in one env step, with its share of the end-of-episode update. Figures are
medians over the timed episodes (after one warm-up episode per case). Each case is timed in wall seconds and
in CPU seconds of the process (``*_per_cpu_s``, ``*_cpu_time``): with one thread the CPU time is the work
done, so on a machine shared with other jobs the CPU-time figures and ratios stay close to an idle machine's
while the wall-clock ones do not. The fraction of tagged agent-steps (all-zero observations) is printed
because the update's cost depends on it: it is highest early in training. One intra-op thread is the
default: the ops are small, so with two threads every op waits for both cores, and when another process holds
one of them each op can stall for a scheduler tick.

Usage::

    python benchmarks/train_throughput.py            # a few minutes on 2 cores
    python benchmarks/train_throughput.py --quick    # 100-step episodes, 2 repetitions, 5 eval episodes
    python benchmarks/train_throughput.py --profile  # also print where the time goes

Like the ``ctma`` command line, the benchmark first lets the heap keep freed memory
(:func:`ctma.learn.trainer.tune_malloc`); ``--no-tune-malloc`` keeps glibc's defaults.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from ctma.learn.trainer import MultiRunTrainer, PaperLoopTrainer, tune_malloc

AGENTS = 10


class _SplitTimer:
    """Times a trainer's update separately from its rollout."""

    def __init__(self, trainer: MultiRunTrainer) -> None:
        self.update = self.update_cpu = 0.0
        original = trainer._update

        def timed_update(*args):  # type: ignore[no-untyped-def]
            start, cpu = time.perf_counter(), time.process_time()
            result = original(*args)
            if trainer.device.type == "cuda":
                torch.cuda.synchronize()
            self.update = time.perf_counter() - start
            self.update_cpu = time.process_time() - cpu
            return result

        trainer._update = timed_update  # type: ignore[method-assign]


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process) of one call."""
    start, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - start, time.process_time() - cpu


def _tagged_fraction(trainer: MultiRunTrainer) -> float:
    obs = trainer.last_rollout.observations if trainer.last_rollout is not None else None
    if obs is None:
        return float("nan")
    return float((obs.reshape(*obs.shape[:3], -1).max(axis=-1) == 0).mean())


def _print(name: str, value: float, unit: str) -> None:
    print(f"{name}: {value:.4g} {unit}" if abs(value) < 100 else f"{name}: {value:.1f} {unit}", flush=True)


def training_cases(args: argparse.Namespace, steps: int, reps: int) -> None:
    """The training cases, interleaved episode by episode, and their ratios against the reference."""
    # A baseline config (every run follows the paper's hyperparameters) with both exact savings on.
    config = {"t0": 2.0, "dedup_tagged": True, "skip_tagged_forward": True}
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() and not args.cpu_only else [])
    trainers: dict[str, tuple[MultiRunTrainer, int]] = {}
    for device in devices:
        suffix = "" if device == "cpu" else f"_{device}"
        trainers[f"1run{suffix}"] = (
            MultiRunTrainer([0], config, steps=steps, culture="pacifist", device=device),
            1,
        )
        trainers[f"{args.runs}runs{suffix}"] = (
            MultiRunTrainer(list(range(args.runs)), config, steps=steps, culture="pacifist", device=device),
            args.runs,
        )
        variants = (
            ("full_rollout", {"skip_tagged_forward": False}),
            ("plain_update", {"dedup_tagged": False}),
            ("unique_views", {"dedup_observations": True}),
        )
        for case, change in variants:
            trainers[f"{args.runs}runs_{case}{suffix}"] = (
                MultiRunTrainer(
                    list(range(args.runs)), {**config, **change}, steps=steps, culture="pacifist", device=device
                ),
                args.runs,
            )
    reference = PaperLoopTrainer(0, config, steps=steps, culture="pacifist")
    splits = {name: _SplitTimer(trainer) for name, (trainer, _) in trainers.items()}
    for trainer, _ in trainers.values():  # warm-up: first-call costs (kernel selection, allocations)
        trainer.train_episode()
    reference.train_episode()

    totals: dict[str, list[float]] = {name: [] for name in trainers}
    cpus: dict[str, list[float]] = {name: [] for name in trainers}
    updates: dict[str, list[float]] = {name: [] for name in trainers}
    tagged: dict[str, list[float]] = {name: [] for name in trainers}
    t_ref: list[float] = []
    cpu_ref: list[float] = []
    for _ in range(reps):
        for name, (trainer, _) in trainers.items():
            wall, cpu = _timed(trainer.train_episode)
            totals[name].append(wall)
            cpus[name].append(cpu)
            updates[name].append(splits[name].update)
            tagged[name].append(_tagged_fraction(trainer))
        wall, cpu = _timed(reference.train_episode)
        t_ref.append(wall)
        cpu_ref.append(cpu)

    med = statistics.median
    print(
        f"# training: steps={steps} reps={reps} threads={torch.get_num_threads()} "
        f"tune_malloc={args.tune_malloc} devices={','.join(devices)} (medians)"
    )
    for name, (_, runs) in trainers.items():
        total, update = med(totals[name]), med(updates[name])
        _print(f"train_{name}_agent_steps_per_s", runs * AGENTS * steps / total, "agent-steps/s")
        _print(
            f"train_{name}_agent_steps_per_cpu_s",
            runs * AGENTS * steps / med(cpus[name]),
            "agent-steps/CPU-s",
        )
        _print(f"train_{name}_seconds_per_{steps}step_episode", total, "s")
        _print(
            f"train_{name}_rollout_seconds_per_episode",
            med(a - b for a, b in zip(totals[name], updates[name], strict=True)),
            "s",
        )
        _print(f"train_{name}_update_seconds_per_episode", update, "s")
        _print(f"train_{name}_tagged_fraction", med(tagged[name]), "of agent-steps")
    _print("reference_agent_steps_per_s", AGENTS * steps / med(t_ref), "agent-steps/s")
    _print("reference_agent_steps_per_cpu_s", AGENTS * steps / med(cpu_ref), "agent-steps/CPU-s")
    _print(f"reference_seconds_per_{steps}step_episode", med(t_ref), "s")
    for name, (_, runs) in trainers.items():
        ratio = med(runs * r / o for r, o in zip(t_ref, totals[name], strict=True))
        _print(f"ratio_{name}_vs_reference", ratio, "x")
        if not name.endswith("_cuda"):  # a GPU's work is not this process's CPU time
            ratio = med(runs * r / o for r, o in zip(cpu_ref, cpus[name], strict=True))
            _print(f"ratio_{name}_vs_reference_cpu_time", ratio, "x")
    many = f"{args.runs}runs"
    update_ratio = med(p / d for p, d in zip(updates[f"{many}_plain_update"], updates[many], strict=True))
    _print(f"ratio_{many}_update_dedup_vs_plain", update_ratio, "x")
    unique_ratio = med(d / u for d, u in zip(updates[many], updates[f"{many}_unique_views"], strict=True))
    _print(f"ratio_{many}_update_unique_views_vs_dedup", unique_ratio, "x")
    rollouts = {
        name: [a - b for a, b in zip(totals[name], updates[name], strict=True)]
        for name in (many, f"{many}_full_rollout")
    }
    rollout_ratio = med(f / s for f, s in zip(rollouts[f"{many}_full_rollout"], rollouts[many], strict=True))
    _print(f"ratio_{many}_rollout_skip_tagged_vs_full", rollout_ratio, "x")

    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        for name in ("1run", many):
            trainer = trainers[name][0]
            with profile(activities=[ProfilerActivity.CPU]) as prof:
                trainer.train_episode()
            print(f"\n# profile of one {name} episode (torch ops, self CPU time)")
            print(
                prof.key_averages().table(
                    sort_by="self_cpu_time_total", row_limit=14, max_name_column_width=36
                )
            )


def evaluation_cases(args: argparse.Namespace) -> None:
    """The 8-trajectory evaluation of one traj_T8_t1.5 checkpoint (fresh networks: the speed is the same)."""
    from ctma.eval.protocol import evaluate
    from ctma.games.crossing.paper.presets import preset
    from ctma.training.run import build_trainer

    config = preset("traj_T8_t1.5")
    protocol = config.evaluation_protocol()
    protocol = protocol.model_copy(update={"episodes": args.eval_episodes})
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() and not args.cpu_only else [])
    print(f"# evaluation: traj_T8_t1.5, {args.eval_episodes} episodes per trajectory (the paper: 30)")
    for device in devices:
        suffix = "" if device == "cpu" else f"_{device}"
        trainer = build_trainer(config, device=device)
        counted: dict[str, Any] = {"steps": 0, "cases": 0}

        def factory(
            case: str, num_envs: int, trainer: MultiRunTrainer = trainer, counted: dict[str, Any] = counted
        ) -> Any:
            counted["cases"] += 1
            return trainer.actor(0, seed=0)

        def on_progress(done: int, total: int, counted: dict[str, Any] = counted) -> None:
            counted["steps"] = total

        seconds, cpu = _timed(
            lambda: evaluate(factory, config.env, protocol, factory=True, on_progress=on_progress)  # noqa: B023
        )
        agent_steps = counted["steps"] * args.eval_episodes * AGENTS
        name = f"eval_traj_T8_{counted['cases']}x{args.eval_episodes}{suffix}"
        _print(f"{name}_seconds", seconds, "s")
        _print(f"{name}_cpu_seconds", cpu, "CPU-s")
        _print(f"{name}_agent_steps_per_s", agent_steps / seconds, "agent-steps/s")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--quick", action="store_true", help="100-step episodes, 2 repetitions, 5 eval episodes"
    )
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
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help="evaluation episodes per trajectory (default 30; --quick 5)",
    )
    parser.add_argument("--no-eval", action="store_true", help="skip the evaluation case")
    parser.add_argument("--no-train", action="store_true", help="skip the training cases")
    parser.add_argument("--cpu-only", action="store_true", help="no GPU cases even when a GPU is present")
    parser.add_argument("--profile", action="store_true", help="print a torch.profiler op table per case")
    parser.add_argument(
        "--no-tune-malloc",
        dest="tune_malloc",
        action="store_false",
        help="keep glibc's malloc defaults (the ctma command line calls ctma.learn.trainer.tune_malloc())",
    )
    args = parser.parse_args(argv)
    steps = args.steps or (100 if args.quick else 300)
    reps = args.reps or (2 if args.quick else 3)
    if args.eval_episodes is None:
        args.eval_episodes = 5 if args.quick else 30
    torch.set_num_threads(args.threads)
    np.random.seed(0)
    if args.tune_malloc:
        tune_malloc()
    if torch.cuda.is_available() and not args.cpu_only:
        print(f"# GPU: {torch.cuda.get_device_name(0)}")
    if not args.no_train:
        training_cases(args, steps, reps)
    if not args.no_eval:
        evaluation_cases(args)


if __name__ == "__main__":
    main()
