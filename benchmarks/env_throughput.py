"""Crossing engine throughput: agent-steps per second with random actions, observations included.

Output: one line per case, ``<case>: <figure> <unit>``, then the ratios against the reference implementation
measured in the same run.

    python benchmarks/env_throughput.py [--steps 300] [--envs 1 16 256]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.reference import ReferenceCrossing


def measure_engine(num_envs: int, steps: int, packed: bool, seed: int = 0) -> float:
    """Agent-steps per second of the batched engine over ``steps`` steps of random actions."""
    env = CrossingVecEnv(num_envs)
    env.reset()
    actions = np.random.default_rng(seed).integers(0, 8, size=(steps, num_envs, env.num_agents))
    start = time.perf_counter()
    for t in range(steps):
        env.step(actions[t], packed=packed)
    elapsed = time.perf_counter() - start
    return steps * num_envs * env.num_agents / elapsed


def measure_reference(steps: int, seed: int = 0) -> float:
    """Agent-steps per second of the plain reference implementation (one env)."""
    env = ReferenceCrossing()
    env.reset()
    actions = np.random.default_rng(seed).integers(0, 8, size=(steps, env.num_agents))
    start = time.perf_counter()
    for t in range(steps):
        env.step(actions[t])
    elapsed = time.perf_counter() - start
    return steps * env.num_agents / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 16, 256])
    args = parser.parse_args()
    reference = measure_reference(args.steps)
    print(f"reference_1env: {reference:.0f} agent-steps/s")
    for num_envs in args.envs:
        for packed in (False, True):
            figure = measure_engine(num_envs, args.steps, packed)
            name = f"engine_{num_envs}envs{'_packed' if packed else ''}"
            print(f"{name}: {figure:.0f} agent-steps/s")
            print(f"{name}_vs_reference: {figure / reference:.1f} x")


if __name__ == "__main__":
    main()
