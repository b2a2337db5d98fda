"""The learner at scale: REINFORCE training of 16, 64 and 256 agents, one network per agent against one network
for the team (``learn.network_groups: team``), on MAgent2's battle (examples/magent2: our team against a
scripted THEM; map sizes 24, 40 and 80 give teams of 16, 64 and 256).

Cases (one line each, ``name: <figure> <unit>``), for ``<n>`` agents and ``<networks>`` ``per_agent`` or
``per_team``:

* ``<n>_<networks>_agent_steps_per_s`` — training throughput: agent-steps (one agent acting in one env step,
  with its share of the end-of-episode update, the battle's own step and its scripted opponent included) per
  wall second, the median over the timed episodes (after one warm-up episode);
* ``<n>_<networks>_agent_steps_per_cpu_s`` — the same per CPU second of the process (one thread: the work
  done, which stays close to an idle machine's when other jobs share it);
* ``<n>_<networks>_rollout_s`` / ``_env_s`` / ``_update_s`` — seconds per episode in the rollout, in the env's
  steps within it (battle and its scripted THEM) and in the update (medians);
* ``<n>_<networks>_peak_rss`` — the peak resident memory of the process that trained the case (each case runs
  in a fresh process, so the peak is its own: the interpreter, torch, MAgent2, the stored rollout and the
  networks);
* ``<n>_<networks>_network_state`` — the bytes of the networks' parameters and Adam's two moments.

Usage::

    python benchmarks/learner_scale.py > docs/results/benchmarks/learner_scale.txt   # a few minutes on 2 cores
    python benchmarks/learner_scale.py --agents 16 --episodes 2                        # one size, quicker
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

MAP_SIZES = {16: 24, 64: 40, 256: 80}
"""Battle's team size is ``floor(0.2 * map_size) ** 2``: the map sizes of teams of 16, 64 and 256."""
NETWORKS = {"per_agent": None, "per_team": "team"}
"""The cases' ``learn.network_groups``: one network per agent (the paper's), one per team."""


def train_case(agents: int, networks: str, steps: int, episodes: int) -> dict[str, Any]:
    """Train one case in this process; return its figures."""
    import torch

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples" / "magent2"))
    import magent2_battle

    from ctma.learn.trainer import MultiRunTrainer, tune_malloc

    torch.set_num_threads(1)
    tune_malloc()
    game = magent2_battle.BattleConfig(env_kwargs={"map_size": MAP_SIZES[agents], "opponent": "scripted"})
    trainer = MultiRunTrainer([0], {"network_groups": NETWORKS[networks]}, env=game, steps=steps, culture="pacifist")
    if trainer.num_agents != agents:
        raise ValueError(f"map size {MAP_SIZES[agents]} gave {trainer.num_agents} agents, not {agents}")
    rollout_s, update_s, total_s, cpu_s, env_s = [], [], [], [], []
    update, env_step, in_env = trainer._update, trainer.env.step, [0.0]  # timed around, not changed

    def timed_update(*args: Any) -> Any:
        start = time.perf_counter()
        result = update(*args)
        update_s.append(time.perf_counter() - start)
        return result

    def timed_step(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        result = env_step(*args, **kwargs)
        in_env[0] += time.perf_counter() - start
        return result

    trainer._update, trainer.env.step = timed_update, timed_step  # type: ignore[method-assign]
    for episode in range(episodes + 1):
        start, cpu, in_env[0] = time.perf_counter(), time.process_time(), 0.0
        trainer.train_episode()
        if episode:  # the first is the warm-up
            total_s.append(time.perf_counter() - start)
            cpu_s.append(time.process_time() - cpu)
            rollout_s.append(total_s[-1] - update_s[-1])
            env_s.append(in_env[0])
    params = sum(p.numel() * p.element_size() for _, p in trainer.policy.stacked_parameters())
    return {
        "agent_steps_per_s": agents * steps / statistics.median(total_s),
        "agent_steps_per_cpu_s": agents * steps / statistics.median(cpu_s),
        "rollout_s": statistics.median(rollout_s),
        "env_s": statistics.median(env_s),
        "update_s": statistics.median(update_s),
        "peak_rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,  # Linux reports KiB
        "network_state": 3 * params,  # parameters, Adam's exp_avg and exp_avg_sq
        "networks": trainer.policy.num_networks,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=list(MAP_SIZES), choices=list(MAP_SIZES))
    parser.add_argument("--steps", type=int, default=25, help="steps per training episode")
    parser.add_argument("--episodes", type=int, default=3, help="timed episodes per case (after one warm-up)")
    parser.add_argument("--case", nargs=2, metavar=("AGENTS", "NETWORKS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:  # a child process: one case, its figures as JSON
        print(json.dumps(train_case(int(args.case[0]), args.case[1], args.steps, args.episodes)))
        return
    header = f"steps={args.steps} episodes={args.episodes} (medians) threads=1 culture=pacifist"
    print(f"# training on battle_v4 against a scripted THEM: {header}")
    for agents in args.agents:
        for networks in NETWORKS:
            command = [sys.executable, __file__, "--case", str(agents), networks]
            command += ["--steps", str(args.steps), "--episodes", str(args.episodes)]
            child = {**os.environ, "OMP_NUM_THREADS": "1"}  # MAgent2's engine, like torch, on one thread
            done = subprocess.run(command, check=True, capture_output=True, text=True, env=child)
            figures = json.loads(done.stdout)
            name = f"{agents}_{networks}"
            print(f"{name}_networks: {figures['networks']} networks")
            print(f"{name}_agent_steps_per_s: {figures['agent_steps_per_s']:.1f} agent-steps/s")
            print(f"{name}_agent_steps_per_cpu_s: {figures['agent_steps_per_cpu_s']:.1f} agent-steps/CPU-s")
            print(f"{name}_rollout_s: {figures['rollout_s']:.4g} s per episode")
            print(f"{name}_env_s: {figures['env_s']:.4g} s per episode")
            print(f"{name}_update_s: {figures['update_s']:.4g} s per episode")
            print(f"{name}_peak_rss: {figures['peak_rss'] / 2**20:.1f} MiB")
            print(f"{name}_network_state: {figures['network_state'] / 2**20:.2f} MiB")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
