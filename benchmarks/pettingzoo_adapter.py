"""PettingZoo adapter cost: agent-steps per second of E raw ``pursuit_v6`` envs against the adapter's E copies.

The raw case steps E ``pursuit_v6.parallel_env()`` in a Python loop with action dicts (what stepping E copies
costs without ctma); ``adapter_plain`` is :class:`ctma.sims.pettingzoo.PettingZooVecSim` with the default hooks
(layers only), ``adapter_pursuit`` the same with examples/pursuit's hooks (positions, the target-zone layer, catch
events). The cases run interleaved, repetition by repetition, so that they share the machine's load; figures are
medians, per wall-clock second and per CPU second of the process (one thread: the work done, whatever else
loads the machine). Output: one line per case, ``<case>: <figure> <unit>``, then each adapter case against the
raw envs measured in the same run, in CPU time (``*_vs_raw``, and ``*_overhead``: the adapter's extra time per
step).

    python benchmarks/pettingzoo_adapter.py [--agent-steps 12800] [--envs 1 8 64] [--reps 3]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ctma.sims.pettingzoo import PettingZooGameConfig, PettingZooVecSim

ENV = "pettingzoo.sisl.pursuit_v6:parallel_env"
MAX_STEPS = 400
"""Steps timed per repetition, at most: fewer than pursuit's 500 cycles, so that no episode ends while timed."""
PLUGIN = Path(__file__).resolve().parents[1] / "examples" / "pursuit" / "pursuit.py"


def pursuit_config() -> Any:
    """examples/pursuit's PursuitConfig (its module imported from the file, as ``ctma --plugin`` does)."""
    spec = importlib.util.spec_from_file_location("pursuit_plugin", PLUGIN)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["pursuit_plugin"] = module
    spec.loader.exec_module(module)
    return module.PursuitConfig()


def rates(agent_steps: int, wall: float, cpu: float) -> tuple[float, float]:
    """Agent-steps per wall-clock second and per CPU second of the process since ``wall`` and ``cpu``."""
    return agent_steps / (time.perf_counter() - wall), agent_steps / max(time.process_time() - cpu, 1e-9)


def raw_case(num_envs: int, steps: int, seed: int) -> Callable[[], tuple[float, float]]:
    """A timed run of ``num_envs`` raw envs: returns agent-steps per second."""
    from pettingzoo.sisl import pursuit_v6

    envs = [pursuit_v6.parallel_env() for _ in range(num_envs)]
    agents = list(envs[0].possible_agents)
    actions = np.random.default_rng(seed).integers(0, 5, size=(steps, num_envs, len(agents)))

    def run() -> tuple[float, float]:
        for e, env in enumerate(envs):  # a new episode, untimed
            env.reset(seed=seed + e)
        wall, cpu = time.perf_counter(), time.process_time()
        for t in range(steps):
            for e, env in enumerate(envs):
                env.step({a: int(actions[t, e, i]) for i, a in enumerate(agents)})
        return rates(steps * num_envs * len(agents), wall, cpu)

    return run


def adapter_case(
    config: PettingZooGameConfig, num_envs: int, steps: int, seed: int
) -> Callable[[], tuple[float, float]]:
    """A timed run of the adapter's ``num_envs`` copies: returns agent-steps per second."""
    sim = PettingZooVecSim(num_envs, config)
    if sim.width:
        sim.set_target_zone(((0, 0), (5, 5)))  # a zone to draw, as a leader sets one
    actions = np.random.default_rng(seed).integers(0, 5, size=(steps, num_envs, sim.num_agents))

    def run() -> tuple[float, float]:
        sim.reset(seed=seed)  # a new episode, untimed
        wall, cpu = time.perf_counter(), time.process_time()
        for t in range(steps):
            sim.step(actions[t])
        return rates(steps * num_envs * sim.num_agents, wall, cpu)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent-steps", type=int, default=12800, help="agent-steps per case and repetition")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 8, 64])
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    plain = PettingZooGameConfig(env=ENV, episode_length=500)
    pursuit = pursuit_config()
    print(f"# agent_steps={args.agent_steps} reps={args.reps} (medians); pursuit_v6 defaults: 8 pursuers, 30 evaders")
    for num_envs in args.envs:
        steps = min(MAX_STEPS, max(1, args.agent_steps // (8 * num_envs)))
        cases = {
            "raw": raw_case(num_envs, steps, seed=0),
            "adapter_plain": adapter_case(plain, num_envs, steps, seed=0),
            "adapter_pursuit": adapter_case(pursuit, num_envs, steps, seed=0),
        }
        figures: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
        for _ in range(args.reps):
            for name, run in cases.items():
                figures[name].append(run())
        wall = {name: statistics.median(w for w, _ in values) for name, values in figures.items()}
        cpu = {name: statistics.median(c for _, c in values) for name, values in figures.items()}
        for name in cases:
            print(f"{name}_{num_envs}envs: {wall[name]:.0f} agent-steps/s")
            print(f"{name}_{num_envs}envs_per_cpu_s: {cpu[name]:.0f} agent-steps/cpu-s")
        for name in ("adapter_plain", "adapter_pursuit"):
            ratio = cpu[name] / cpu["raw"]
            print(f"{name}_{num_envs}envs_vs_raw: {ratio:.2f} x")
            print(f"{name}_{num_envs}envs_overhead: {100 * (1 / ratio - 1):.0f} %")


if __name__ == "__main__":
    main()
