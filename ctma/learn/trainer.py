"""Train R independent REINFORCE runs in one process, sharing each step's batched forward.

Each run has its own seed, networks, Adam state, temperature schedule, action-sampling stream and per-episode
update; runs share only the machinery (one engine with R * B envs, one stacked policy, one backward per
update). A run trained inside a batch ends with the same parameters as the same run trained alone (to float
rounding), and one run with one env is the paper's sequential loop: 10 independent networks, one update per
network per episode (docs/crossing.md, "How the original trained").

Runs may be grid configs of the same shape: they share the number of agents, steps, envs per run, the env, the
normalisation (``norm``, ``stable_norm``), parameter sharing, ``dedup_tagged``, ``dedup_observations``,
``skip_tagged_forward`` and Adam's betas/eps; gamma, lr, max_grad_norm, return_eps, normalize_returns, the
temperature schedule (t0, episodes), episode_aggregation, the culture and the zone schedule may differ per run.

Random streams (all from :mod:`ctma.seeding` with the run's seed): network k of run r is initialised from
``policy_generator(seed_r, k)`` and actions are sampled from ``numpy_rng(seed_r, "actions")``.

Speed: the update recomputes the log-probabilities in batched chunks after the rollout instead of keeping
each step's autograd graph alive through the episode. The networks are tiny, so the work is many small ops:
prefer ``torch.set_num_threads(1)`` (with two threads each op waits for both cores, and stalls while another
process holds one), and a process that trains for long may call :func:`tune_malloc` once. See
``benchmarks/train_throughput.py`` and docs/performance.md.
"""

from __future__ import annotations

import ctypes
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
import torch
from torch import Tensor

from ctma.config import build, coerce
from ctma.eval.metrics import GAME_REGION, RegionDefault, game_metric
from ctma.eval.protocol import game_config
from ctma.learn.networks import BatchedTeamPolicy, game_network_sizes, observations_tensor, unpack_layers
from ctma.learn.reinforce import (
    ReinforceConfig,
    StackedAdam,
    discounted_returns,
    make_optimizer,
    normalize_returns,
    policy_gradient_step,
)
from ctma.learn.rollout import (
    CultureCallable,
    PolicyActor,
    Rollout,
    ZoneScheduleLike,
    collect_rollout,
    reset_cultures,
)
from ctma.learn.schedules import TemperatureSchedule
from ctma.seeding import numpy_rng
from ctma.sims.protocol import SuccessMetric, Zone, make_vec_sim

STATE_FORMAT = "ctma.learn.MultiRunTrainer"
STATE_VERSION = 1
EMA_DECAY = 0.99

# Fields that must be equal across the runs of one trainer (they fix the shapes or the shared optimiser).
_SHARED_FIELDS = (
    "norm", "stable_norm", "share_parameters", "adam_betas", "adam_eps", "dedup_tagged", "dedup_observations",
    "skip_tagged_forward", "network_groups",
)

Callback = Callable[[list[dict[str, Any]]], Any]


class MultiRunTrainer:
    """R independent REINFORCE training runs stepped together.

    Args:
        seeds: One root seed per run (R = len(seeds)).
        config: One :class:`ReinforceConfig` for every run, one per run, or a mapping (validated). Default:
            the paper's hyperparameters with t0 = 1.
        env: The game: any game config (:class:`~ctma.sims.protocol.GameConfig`, e.g. a
            :class:`~ctma.games.crossing.config.CrossingConfig`), a mapping of its fields (``sim: ID`` picks
            another game than the default), None (the default game, the paper's), or a batched sim with
            R * envs_per_run envs (e.g. a test double). A config is built with ``episode_length = steps``. The
            networks take the game's own shapes (:func:`~ctma.learn.networks.game_network_sizes`: layers, view,
            actions).
        steps: Steps per episode (T).
        envs_per_run: B, episodes per run per update (1 = the paper).
        culture: ``culture(events, env_rewards) -> (E, N)`` shaped reward, a culture id (``ctma.cultures``),
            one per run, or None (no shaped reward).
        zone_schedule: A zone schedule for every run, one per run (None entries: no zone changes), or None.
        callbacks: Callables called with each episode's per-run metrics (a list of dicts); the only hook into
            the loop. A callback returning ``False`` stops :meth:`train`.
        update_chunk_samples: Samples (all members together) per forward/backward chunk of the update; it
            bounds memory and does not change the result beyond float rounding (512 was fastest on a 2-core
            Zen 4).
        crossed_region: The region of the game's success metric (the ``crossed`` curve) when it counts inside
            one; unset: the game's own (the Crossing's: the paper's, map x >= 31).
        device: Where the networks live and the forwards and updates run (``"cpu"``, ``"cuda"``, a
            ``torch.device``); the engine stays on the CPU (numpy). A runtime choice: results agree across
            devices to float rounding, and :meth:`state_dict` is always on the CPU.
    """

    def __init__(
        self,
        seeds: Sequence[int],
        config: ReinforceConfig
        | Mapping[str, Any]
        | Sequence[ReinforceConfig | Mapping[str, Any]]
        | None = None,
        *,
        env: Any = None,
        steps: int = 300,
        envs_per_run: int = 1,
        culture: CultureCallable | str | Sequence[CultureCallable | str | None] | None = None,
        zone_schedule: ZoneScheduleLike | Sequence[ZoneScheduleLike | None] | None = None,
        callbacks: Sequence[Callback] = (),
        update_chunk_samples: int = 512,
        crossed_region: Zone | Literal[RegionDefault.GAME] = GAME_REGION,
        device: str | torch.device = "cpu",
    ) -> None:
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise ValueError("seeds must hold at least one seed (one per run)")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        if isinstance(envs_per_run, bool) or not isinstance(envs_per_run, int) or envs_per_run < 1:
            raise ValueError(f"envs_per_run must be an integer >= 1, got {envs_per_run!r}")
        if update_chunk_samples < 1:
            raise ValueError(f"update_chunk_samples must be >= 1, got {update_chunk_samples}")
        self.seeds = seeds
        self.num_runs = len(seeds)
        self.steps = steps
        self.envs_per_run = envs_per_run
        self.configs = _per_run_configs(config, self.num_runs)
        self.update_chunk_samples = int(update_chunk_samples)
        self.crossed_region = crossed_region
        self.callbacks: list[Callback] = list(callbacks)

        self.env = make_env(env, self.num_runs * self.envs_per_run, self.steps)
        self.num_agents = int(self.env.num_agents)
        self.success: SuccessMetric = _training_metric(self.env, crossed_region)
        """The game's success metric the ``crossed`` and ``crossed_ema`` values count (the Crossing's: agents
        crossed)."""
        first = self.configs[0]
        self.networks_per_run = 1 if first.share_parameters else self.num_agents
        members_per_network = self.num_agents if first.share_parameters else 1
        self.agent_networks: list[int] | None = None
        """The network of each agent of a run (``network_groups``), or None (one per agent, or one shared)."""
        member_networks = None
        if first.network_groups is not None:
            self.agent_networks = agent_networks(first.network_groups, self.env)
            self.networks_per_run = max(self.agent_networks) + 1
            member_networks = [r * self.networks_per_run + k for r in range(self.num_runs) for k in self.agent_networks]
        self.policy = BatchedTeamPolicy(
            self.num_runs * self.num_agents,
            seeds=seeds,
            norm=first.norm,
            stable_norm=first.stable_norm,
            members_per_network=members_per_network,
            member_networks=member_networks,
            **game_network_sizes(self.env),
        ).to(device)
        self.device = self.policy.device
        self.optimizer: StackedAdam = make_optimizer(
            self.policy,
            lr=self._per_network([c.lr for c in self.configs]),
            betas=first.adam_betas,
            eps=first.adam_eps,
        )
        self.schedules = [TemperatureSchedule(c.t0, c.episodes) for c in self.configs]
        self.rngs = [numpy_rng(s, "actions") for s in seeds]
        self.cultures = _per_run_cultures(culture, self.num_runs)
        self.zone_schedules = _per_env_schedules(zone_schedule, self.num_runs, envs_per_run)
        self.episode = 0
        self.crossed_ema: list[float | None] = [None] * self.num_runs
        self.last_rollout: Rollout | None = None
        self.stop_requested = False

    # --------------------------------------------------------------------------------------------- set-up
    def _per_network(self, values: Sequence[Any]) -> np.ndarray:
        return np.repeat(np.asarray(values, dtype=np.float64), self.networks_per_run)

    def _max_grad_norms(self) -> np.ndarray | None:
        norms = [math.inf if c.max_grad_norm is None else c.max_grad_norm for c in self.configs]
        if all(math.isinf(n) for n in norms):
            return None
        return self._per_network(norms)

    # ------------------------------------------------------------------------------------------- training
    def temperatures(self, episode: int | None = None) -> list[float]:
        """Each run's temperature for 0-based episode ``episode`` (default: the next episode to train)."""
        ep = self.episode if episode is None else episode
        return [schedule(ep) for schedule in self.schedules]

    def last_temperature(self, run: int) -> float:
        """Run ``run``'s temperature of the last trained episode (a checkpoint's temperature; episode 0's if
        none was trained yet)."""
        return self.schedules[run](max(0, self.episode - 1))

    def train_episode(self) -> list[dict[str, Any]]:
        """Play one episode in every env, update every run once, call the callbacks; return per-run metrics.

        Each run's metrics dict holds ``run``, ``seed``, ``episode`` (0-based index of the episode just
        trained), ``temperature``, ``env_reward`` and ``culture_reward`` (per agent, summed over steps, mean
        over the run's envs), ``apples_per_agent``, ``crossed`` (the game's success metric, :attr:`success`;
        mean over the run's envs), ``crossed_ema`` (0.99 / 0.01, starting at the first episode's value),
        ``grad_norm`` and ``loss`` (per network, before clipping).
        """
        temps = self.temperatures()
        rollout = collect_rollout(
            self.env,
            self.policy,
            temps,
            self.rngs,
            self.steps,
            culture=self.cultures,
            zone_schedules=self.zone_schedules,
            crossed_region=self.crossed_region,
            skip_tagged=self.configs[0].skip_tagged_forward,
            metric=self.success,
        )
        norms, losses = self._update(rollout, temps)
        metrics = self._metrics(rollout, temps, norms, losses)
        self.episode += 1
        self.last_rollout = rollout
        self.stop_requested = False
        for callback in self.callbacks:
            if callback(metrics) is False:
                self.stop_requested = True
        return metrics

    def train(self, episodes: int) -> list[list[dict[str, Any]]]:
        """Train up to ``episodes`` episodes, stopping after one where a callback returned False.

        Returns:
            Each trained episode's per-run metrics.
        """
        history = []
        for _ in range(episodes):
            history.append(self.train_episode())
            if self.stop_requested:
                break
        return history

    def _update(self, rollout: Rollout, temps: Sequence[float]) -> tuple[Tensor, Tensor]:
        t, e, n = rollout.actions.shape
        runs, b = self.num_runs, self.envs_per_run
        rewards = rollout.rewards()
        gammas = np.repeat([c.gamma for c in self.configs], b)[:, None]  # (E, 1)
        returns = torch.from_numpy(discounted_returns(rewards, gammas))  # (T, E, N) float64
        weights = torch.empty((t, e, n), dtype=torch.float32)
        for r, cfg in enumerate(self.configs):
            sl = slice(r * b, (r + 1) * b)
            if cfg.normalize_returns:
                weights[:, sl] = normalize_returns(returns[:, sl], cfg.return_eps)
            else:
                weights[:, sl] = returns[:, sl].to(torch.float32)
            if cfg.episode_aggregation == "mean" and b > 1:
                weights[:, sl] /= b
        # Batch-major samples (T * B, R * N): sample (t, b), member (r, i).
        obs = observations_tensor(rollout.observations)  # (T, E, N, W, D) packed or (T, E, N, L, W, D)
        obs = (
            obs.reshape(t, runs, b, n, *obs.shape[3:])
            .transpose(1, 2)
            .reshape(t * b, runs * n, *obs.shape[3:])
        )
        acts = (
            torch.from_numpy(rollout.actions).reshape(t, runs, b, n).transpose(1, 2).reshape(t * b, runs * n)
        )
        w = weights.reshape(t, runs, b, n).transpose(1, 2).reshape(t * b, runs * n)
        member_temps = torch.as_tensor(np.repeat(np.asarray(temps, dtype=np.float64), n), dtype=torch.float32)
        return policy_gradient_step(
            self.policy,
            self.optimizer,
            obs,
            acts,
            w,
            member_temps,
            self._max_grad_norms(),
            chunk_samples=self.update_chunk_samples,
            dedup_tagged=self.configs[0].dedup_tagged,
            dedup_observations=self.configs[0].dedup_observations,
        )

    def _metrics(
        self, rollout: Rollout, temps: Sequence[float], norms: Tensor, losses: Tensor
    ) -> list[dict[str, Any]]:
        b, k = self.envs_per_run, self.networks_per_run
        env_reward = rollout.env_rewards.sum(axis=0, dtype=np.float64)  # (E, N)
        culture_reward = rollout.culture_rewards.sum(axis=0, dtype=np.float64)
        crossed = rollout.crossed()
        apples = rollout.total_apples()
        out = []
        for r in range(self.num_runs):
            sl = slice(r * b, (r + 1) * b)
            value = float(crossed[sl].mean())
            previous = self.crossed_ema[r]
            ema = value if previous is None else EMA_DECAY * previous + (1.0 - EMA_DECAY) * value
            self.crossed_ema[r] = ema
            out.append(
                {
                    "run": r,
                    "seed": self.seeds[r],
                    "episode": self.episode,
                    "temperature": float(temps[r]),
                    "env_reward": env_reward[sl].mean(axis=0).tolist(),
                    "culture_reward": culture_reward[sl].mean(axis=0).tolist(),
                    "apples_per_agent": float(apples[sl].mean() / self.num_agents),
                    "crossed": value,
                    "crossed_ema": ema,
                    "grad_norm": norms[r * k : (r + 1) * k].tolist(),
                    "loss": losses[r * k : (r + 1) * k].tolist(),
                }
            )
        return out

    # --------------------------------------------------------------------------------------- policies/actors
    def run_networks(self, run: int) -> range:
        """Indices of run ``run``'s networks in the stacked policy."""
        self._check_run(run)
        return range(run * self.networks_per_run, (run + 1) * self.networks_per_run)

    def policy_for_run(self, run: int) -> BatchedTeamPolicy:
        """A copy of run ``run``'s networks as a one-team policy (N members)."""
        return self.policy.select_networks(list(self.run_networks(run)), member_networks=self.agent_networks)

    def actor(self, run: int, temperature: float | None = None, seed: int = 0) -> PolicyActor:
        """An evaluation actor ``actor(obs (B, N, W, D) packed or (B, N, L, W, D)) -> (B, N)`` of run ``run``.

        Args:
            run: The run.
            temperature: Sampling temperature; default :meth:`last_temperature` (the original evaluated at the
                checkpoint's training temperature).
            seed: Seed of the actor's sampling stream.
        """
        temp = self.last_temperature(run) if temperature is None else temperature
        return PolicyActor(self.policy_for_run(run), temp, seed)

    def _check_run(self, run: int) -> None:
        if not 0 <= run < self.num_runs:
            raise IndexError(f"run {run} out of range 0..{self.num_runs - 1}")

    # ------------------------------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume bit-identically: ``{"format", "version", "meta", "tensors"}``.

        ``tensors`` maps names to tensors (network parameters stacked over all runs' networks, Adam moments,
        Adam step and per-network lr); ``meta`` is JSON-able (episode, seeds, configs, EMA values, the numpy
        sampling-generator states with big integers as decimal strings). Nothing is pickled. The update uses
        no torch random numbers, so there is no torch RNG state to keep.
        """
        return self._state(range(self.num_runs))

    def run_state_dict(self, run: int) -> dict[str, Any]:
        """Run ``run``'s state alone, loadable by a one-run trainer (or :meth:`load_run_state_dict`)."""
        self._check_run(run)
        return self._state([run])

    def _state(self, runs: Sequence[int]) -> dict[str, Any]:
        nets = [k for r in runs for k in self.run_networks(r)]
        index = torch.as_tensor(nets)
        tensors: dict[str, Tensor] = {}
        # On the CPU whatever the trainer's device: checkpoints load anywhere.
        for name, p in self.policy.stacked_parameters():
            tensors[f"policy.{name}"] = p.detach().cpu()[index].clone()
        opt = self.optimizer.state_dict()
        for key, value in opt.items():
            if key == "step":
                tensors["adam.step"] = value.cpu().clone()
            else:
                tensors[f"adam.{key}"] = value.cpu()[index].clone()
        meta = {
            "episode": self.episode,
            "seeds": [self.seeds[r] for r in runs],
            "configs": [self.configs[r].model_dump(mode="json") for r in runs],
            "steps": self.steps,
            "envs_per_run": self.envs_per_run,
            "num_agents": self.num_agents,
            "crossed_ema": [self.crossed_ema[r] for r in runs],
            "rng_states": [_jsonable_rng_state(self.rngs[r]) for r in runs],
        }
        json.dumps(meta)  # fail here, not in the checkpoint writer, if something is not JSON-able
        return {"format": STATE_FORMAT, "version": STATE_VERSION, "meta": meta, "tensors": tensors}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` (of a trainer with the same runs, shapes and configs).

        Raises:
            ValueError: If the state's format, runs, shapes or configs do not match this trainer.
        """
        self._load(state, list(range(self.num_runs)))

    def load_run_state_dict(self, run: int, state: Mapping[str, Any]) -> None:
        """Put a one-run state (:meth:`run_state_dict`) into run slot ``run`` (its episode must match)."""
        self._check_run(run)
        self._load(state, [run])

    def _load(self, state: Mapping[str, Any], runs: list[int]) -> None:
        if state.get("format") != STATE_FORMAT or state.get("version") != STATE_VERSION:
            raise ValueError(
                f"not a trainer state: format {state.get('format')!r} version {state.get('version')!r}, "
                f"expected {STATE_FORMAT!r} version {STATE_VERSION}"
            )
        meta, tensors = state["meta"], state["tensors"]
        if len(meta["seeds"]) != len(runs):
            raise ValueError(f"the state holds {len(meta['seeds'])} runs, expected {len(runs)}")
        for key, mine in (
            ("steps", self.steps),
            ("envs_per_run", self.envs_per_run),
            ("num_agents", self.num_agents),
        ):
            if meta[key] != mine:
                raise ValueError(f"the state has {key} = {meta[key]}, this trainer has {mine}")
        configs = [build(ReinforceConfig, c) for c in meta["configs"]]
        for r, cfg in zip(runs, configs, strict=True):
            if cfg != self.configs[r]:
                raise ValueError(
                    f"run {r}: the state's config {cfg!r} differs from this trainer's {self.configs[r]!r}"
                )
        if len(runs) != self.num_runs and int(meta["episode"]) != self.episode:
            raise ValueError(f"the run state is at episode {meta['episode']}, this trainer at {self.episode}")
        nets = torch.as_tensor([k for r in runs for k in self.run_networks(r)])
        with torch.no_grad():
            for name, p in self.policy.stacked_parameters():
                _copy_rows(p, nets, tensors[f"policy.{name}"], f"policy.{name}")
            for i, (m, v) in enumerate(zip(self.optimizer.exp_avg, self.optimizer.exp_avg_sq, strict=True)):
                _copy_rows(m, nets, tensors[f"adam.exp_avg.{i}"], f"adam.exp_avg.{i}")
                _copy_rows(v, nets, tensors[f"adam.exp_avg_sq.{i}"], f"adam.exp_avg_sq.{i}")
        lr = torch.as_tensor(tensors["adam.lr"], dtype=torch.float64).numpy()
        self.optimizer.lr[nets.numpy()] = lr
        self.optimizer.steps = int(torch.as_tensor(tensors["adam.step"]).item())
        for j, r in enumerate(runs):
            self.seeds[r] = int(meta["seeds"][j])
            self.crossed_ema[r] = meta["crossed_ema"][j]
            self.rngs[r] = _rng_from_state(meta["rng_states"][j])
        self.episode = int(meta["episode"])


def agent_networks(groups: str | Sequence[int], env: Any) -> list[int]:
    """The network of each agent of a run for a config's ``network_groups``.

    Args:
        groups: ``"team"`` (one network per team: the game's ``team_of``, from the sim or its config) or one
            group index per agent.
        env: The batched sim the run trains in.

    Raises:
        ValueError: In one line, if the list's length is not the number of agents, or the game names no
            teams for ``"team"``.
    """
    num_agents = int(env.num_agents)
    if groups == "team":
        team_of = getattr(env, "team_of", None)
        if team_of is None:
            team_of = getattr(getattr(env, "config", None), "team_of", None)
        if team_of is None:
            raise ValueError(
                f"network_groups='team' needs the game's team_of (one team per agent); {type(env).__name__} "
                "and its config have none: give network_groups as one group index per agent"
            )
        teams = [int(t) for t in team_of]
        # Teams a run's agents belong to, renumbered 0..K-1 in order of first appearance.
        order = list(dict.fromkeys(teams))
        return [order.index(t) for t in teams]
    mapping = [int(g) for g in groups]
    if len(mapping) != num_agents:
        raise ValueError(
            f"network_groups holds {len(mapping)} group indices, the game has {num_agents} agents: give one "
            "per agent, or 'team'"
        )
    return mapping


def make_env(env: Any, num_envs: int, steps: int) -> Any:
    """The sim a trainer steps: built from a game config (``episode_length = steps``) or checked if given.

    Args:
        env: A game config (any :class:`~ctma.sims.protocol.GameConfig`), a mapping of its fields (of the
            default game's unless ``sim: ID`` names another game), None (the default game, the paper's) or a
            batched sim.
        num_envs: The number of envs the trainer needs.
        steps: Steps per episode.

    Raises:
        ValueError: If a given sim does not have ``num_envs`` envs.
    """
    if env is None or isinstance(env, Mapping) or isinstance(getattr(env, "vec_sim_id", None), str):
        return make_vec_sim(game_config(env, what="env", episode_length=steps), num_envs)
    if int(env.num_envs) != num_envs:
        raise ValueError(f"the env has {env.num_envs} envs, expected runs * envs_per_run = {num_envs}")
    return env


def _training_metric(env: Any, crossed_region: Zone | Literal[RegionDefault.GAME]) -> SuccessMetric:
    """The success metric a trainer's ``crossed`` counts: the game's (its sim's config's) over ``crossed_region``."""
    metric = game_metric(env, crossed_region)
    assert metric is not None  # a zone or the game's own region: always a metric
    return metric


def tune_malloc(mmap_threshold: int = 32 * 2**20, trim_threshold: int = 2**30) -> bool:
    """Opt-in, process-wide: make glibc's malloc keep freed memory instead of returning it to the OS.

    The update allocates and frees many tensors of a few MB per chunk. With glibc's defaults these are often
    served by fresh ``mmap`` pages or a re-grown heap, so every chunk pays page faults (up to a third of the
    update's time in our measurements, seen as system time). Raising the mmap and trim thresholds lets the
    heap reuse that memory; the cost is that the process keeps its peak heap size. Call it once at the start
    of a training process: the ``ctma`` command line and its process-pool and Ray workers do; the library
    never calls it on its own (the benchmark does unless ``--no-tune-malloc``).

    Returns:
        True if both settings were applied (Linux with glibc), False otherwise.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(
        libc.mallopt(m_mmap_threshold, int(mmap_threshold)) == 1
        and libc.mallopt(m_trim_threshold, int(trim_threshold)) == 1
    )


def _copy_rows(dest: Tensor, rows: Tensor, value: Any, name: str) -> None:
    value = torch.as_tensor(value)
    expected = (len(rows), *dest.shape[1:])
    if tuple(value.shape) != expected:
        raise ValueError(f"{name}: shape {tuple(value.shape)}, expected {expected}")
    dest[rows.to(dest.device)] = value.to(device=dest.device, dtype=dest.dtype)


def _jsonable_rng_state(rng: np.random.Generator) -> dict[str, Any]:
    return _stringify(rng.bit_generator.state)


def _stringify(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _stringify(v) for k, v in value.items()}
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return value


def _rng_from_state(state: Mapping[str, Any]) -> np.random.Generator:
    name = state["bit_generator"]
    bit_generator = getattr(np.random, name)()
    bit_generator.state = _unstringify(state)
    return np.random.Generator(bit_generator)


def _unstringify(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: (v if k == "bit_generator" else _unstringify(v)) for k, v in value.items()}
    if isinstance(value, str):
        return int(value)
    return value


def _per_run_configs(config: Any, runs: int) -> list[ReinforceConfig]:
    def one(c: Any) -> ReinforceConfig:
        return coerce(ReinforceConfig, c, what="config")

    if config is None or isinstance(config, (ReinforceConfig, Mapping)):
        configs = [one(config)] * runs
    else:
        configs = [one(c) for c in config]
        if len(configs) != runs:
            raise ValueError(f"got {len(configs)} configs for {runs} runs (give one, or one per run)")
    for field in _SHARED_FIELDS:
        values = {json.dumps(getattr(c, field)) for c in configs}
        if len(values) > 1:
            raise ValueError(f"all runs of one trainer must share {field!r}; got {sorted(values)}")
    return configs


def _per_run_cultures(culture: Any, runs: int) -> list[CultureCallable | None] | CultureCallable | None:
    def one(c: Any) -> CultureCallable | None:
        if c is None or callable(c):
            return c
        if isinstance(c, str):
            from ctma.cultures import make_culture

            return make_culture(c)
        raise TypeError(f"culture must be a callable, a culture id or None, got {type(c).__name__}")

    if culture is None or callable(culture) or isinstance(culture, str):
        return one(culture)
    listed = [one(c) for c in culture]
    if len(listed) != runs:
        raise ValueError(f"got {len(listed)} cultures for {runs} runs (give one, or one per run)")
    return listed


def _per_env_schedules(schedule: Any, runs: int, envs_per_run: int) -> Any:
    if schedule is None or hasattr(schedule, "zone_at"):
        return schedule
    listed = list(schedule)
    if len(listed) != runs:
        raise ValueError(f"got {len(listed)} zone schedules for {runs} runs (give one, or one per run)")
    return [s for s in listed for _ in range(envs_per_run)]


class PaperLoopTrainer:
    """The original's sequential training loop, written plainly: the oracle for tests and benchmarks.

    One env, N :class:`~ctma.learn.networks.PaperPolicy` modules each with its own ``torch.optim.Adam``; every
    step runs N batch-1 forwards (keeping each log-probability's graph, as the original did), samples each
    agent's action by inverse CDF from the run's ``numpy_rng(seed, "actions")`` stream (N uniforms per step,
    the same stream :class:`MultiRunTrainer` uses), and after the episode each agent computes its discounted
    returns, z-scores them, backpropagates the summed loss, clips its gradient norm and takes one Adam step.

    Args:
        seed: The run's root seed (network i is ``PaperPolicy(seed, i)``).
        config: The run's :class:`ReinforceConfig` (``episode_aggregation`` and ``share_parameters`` unused;
            sharing is not supported here).
        env: A game config, a mapping of its fields, None (the paper's game) or a one-env sim (as
            :class:`MultiRunTrainer` takes it; the networks take the game's shapes).
        steps: Steps per episode.
        culture: Shaped-reward callable or culture id, or None.
        zone_schedule: A zone schedule, or None.
    """

    def __init__(
        self,
        seed: int,
        config: ReinforceConfig | Mapping[str, Any] | None = None,
        *,
        env: Any = None,
        steps: int = 300,
        culture: CultureCallable | str | None = None,
        zone_schedule: ZoneScheduleLike | None = None,
        crossed_region: Zone | Literal[RegionDefault.GAME] = GAME_REGION,
    ) -> None:
        from ctma.eval.metrics import EpisodeMetrics
        from ctma.learn.networks import PaperPolicy

        self.config = _per_run_configs(config, 1)[0]
        if self.config.share_parameters or self.config.network_groups is not None:
            raise ValueError(
                "PaperLoopTrainer has one network per agent; share_parameters and network_groups are not supported"
            )
        self.seed = int(seed)
        self.steps = int(steps)
        self.env = make_env(env, 1, self.steps)
        self.num_agents = int(self.env.num_agents)
        size = game_network_sizes(self.env)
        self.num_layers = size["in_layers"]
        self.policies = [
            PaperPolicy(self.seed, i, norm=self.config.norm, stable_norm=self.config.stable_norm, **size)
            for i in range(self.num_agents)
        ]
        self.optimizers = [
            torch.optim.Adam(
                p.parameters(), lr=self.config.lr, betas=self.config.adam_betas, eps=self.config.adam_eps
            )
            for p in self.policies
        ]
        self.schedule = TemperatureSchedule(self.config.t0, self.config.episodes)
        self.rng = numpy_rng(self.seed, "actions")
        self.culture = _per_run_cultures(culture, 1)
        self.zone_schedule = zone_schedule
        self.crossed_region = crossed_region
        self.success: SuccessMetric = _training_metric(self.env, crossed_region)
        """The game's success metric ``crossed`` counts (as :attr:`MultiRunTrainer.success`)."""
        self._metrics_cls = EpisodeMetrics
        self.episode = 0

    def train_episode(self) -> dict[str, Any]:
        """Play and learn from one episode; return its metrics (the keys of one run of MultiRunTrainer)."""
        cfg, n = self.config, self.num_agents
        temp = self.schedule(self.episode)
        region = None if self.crossed_region is GAME_REGION else self.crossed_region
        metrics = self._metrics_cls(1, n, region, metric=self.success)
        log_probs: list[list[Tensor]] = [[] for _ in range(n)]
        rewards: list[list[float]] = [[] for _ in range(n)]
        env_total = np.zeros(n)
        culture_total = np.zeros(n)
        obs = self.env.reset(packed=True)
        reset_cultures(self.culture)  # a stateful culture starts a new episode, as in the batched rollout
        for frame in range(self.steps):
            if self.zone_schedule is not None:
                self.env.set_target_zone(self.zone_schedule.zone_at(frame))
            # (N, L, W, D): the packed (E, N, W, D) integers unpacked, or the sim's unpacked layers.
            layers = torch.from_numpy(unpack_layers(obs[0], self.num_layers, packed=np.ndim(obs) == 4))
            uniforms = self.rng.random((1, n))[0]
            actions = np.zeros((1, n), dtype=np.int64)
            for i, policy in enumerate(self.policies):
                logp = policy.log_probs(layers[i : i + 1], temp)[0]  # batch-1 forward, graph kept
                cdf = np.cumsum(logp.detach().exp().numpy(), dtype=np.float64)
                action = int((cdf[:-1] <= uniforms[i]).sum())
                actions[0, i] = action
                log_probs[i].append(logp[action])
            result = self.env.step(actions, packed=True)
            shaped = np.zeros((1, n), dtype=np.float32)
            if self.culture is not None:
                shaped = np.asarray(self.culture(result.events, result.rewards), dtype=np.float32)  # type: ignore[operator]
            for i in range(n):
                rewards[i].append(float(result.rewards[0, i]) + float(shaped[0, i]))
            env_total += result.rewards[0]
            culture_total += shaped[0]
            metrics.update(result.rewards, result.events)
            obs = result.observations
        norms, losses = [], []
        for i, (policy, optimizer) in enumerate(zip(self.policies, self.optimizers, strict=True)):
            running, returns = 0.0, []
            for r in reversed(rewards[i]):
                running = r + cfg.gamma * running
                returns.insert(0, running)
            g = torch.tensor(returns, dtype=torch.float32)
            if cfg.normalize_returns and len(returns) > 1:
                g = (g - g.mean()) / (g.std() + cfg.return_eps)
            elif cfg.normalize_returns:
                g = g - g.mean()
            loss = torch.stack([-lp * gi for lp, gi in zip(log_probs[i], g, strict=True)]).sum()
            optimizer.zero_grad()
            loss.backward()
            max_norm = math.inf if cfg.max_grad_norm is None else cfg.max_grad_norm
            norms.append(float(torch.nn.utils.clip_grad_norm_(policy.parameters(), max_norm)))
            optimizer.step()
            losses.append(float(loss.detach()))
        crossed = float(metrics.success()[0])
        self.episode += 1
        return {
            "episode": self.episode - 1,
            "temperature": temp,
            "env_reward": env_total.tolist(),
            "culture_reward": culture_total.tolist(),
            "apples_per_agent": float(metrics.apples_per_agent()[0]),
            "crossed": crossed,
            "grad_norm": norms,
            "loss": losses,
        }
