"""Collect synchronous batches of episodes from the batched engine, and evaluation actors built from policies.

Layout: R training runs each own B envs of one batched sim (:class:`~ctma.sims.protocol.VecSim`) with
E = R * B envs; env e = r * B + b. The policy has M = R * N members (run r's agent i is member r * N + i).
Each step runs one batched, gradient-free forward for all runs and envs; each run samples its actions by
inverse CDF from its own numpy Generator (B * N uniforms per step, drawn in (b, i) order), so run r's samples
never depend on the other runs in the batch.

Shapes are the game's: a rollout stores the observations as the sim returns them for ``packed=True`` (integers
``(E, N, W, D)`` with bit k = layer k, or unpacked layers ``(E, N, L, W, D)``; see
:class:`~ctma.sims.protocol.GameConfig`) and samples among the policy's ``num_actions`` actions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
import torch

from ctma.eval.metrics import GAME_REGION, EpisodeMetrics, RegionDefault, game_metric
from ctma.learn.networks import BatchedTeamPolicy, observations_tensor, packed_capacity
from ctma.sims.protocol import SuccessMetric, Zone

CultureCallable = Callable[[Any, np.ndarray], np.ndarray]
"""``culture(events, env_rewards) -> (E, N)``: a shaped reward from a step's events (the game's
:class:`~ctma.sims.protocol.SimEvents` and its own fields) and env rewards."""


class ZoneScheduleLike(Protocol):
    """Anything with ``zone_at(frame) -> Zone | None`` (see :mod:`ctma.sims.zones`)."""

    def zone_at(self, frame: int) -> Zone | None: ...


@dataclass
class Rollout:
    """One synchronous batch of episodes (T steps in E envs of N agents).

    Attributes:
        observations: (T, E, N, W, D) packed (uint8 for the Crossing), or (T, E, N, L, W, D) for a sim that
            hands out unpacked layers: the observation each step's action was chosen from, as the sim gave it.
        actions: int64 (T, E, N), as sampled (the env replaces those of tagged agents by NOOP).
        env_rewards: float32 (T, E, N), the env's rewards (apples, river penalty).
        culture_rewards: float32 (T, E, N), the culture's shaped rewards.
        crossed_agents: (E, N): each agent's value of the game's success metric (:attr:`metric`): for a latched
            one bool, it held at some step (the Crossing's: the agent ate at least one apple inside the crossed
            region); for a summed one its hits summed over the steps.
        apples: int (E, N): apples eaten by each agent.
        temperatures: float (R,), the temperature each run sampled with.
        metric: The success metric :attr:`crossed_agents` counts (``None``: built by hand, unnamed).
    """

    observations: np.ndarray
    actions: np.ndarray
    env_rewards: np.ndarray
    culture_rewards: np.ndarray
    crossed_agents: np.ndarray
    apples: np.ndarray
    temperatures: np.ndarray
    metric: SuccessMetric | None = None

    @property
    def num_steps(self) -> int:
        return int(self.actions.shape[0])

    @property
    def num_envs(self) -> int:
        return int(self.actions.shape[1])

    @property
    def num_agents(self) -> int:
        return int(self.actions.shape[2])

    def crossed(self) -> np.ndarray:
        """(E,): the game's success metric in each env's episode (the Crossing's: agents crossed, the paper's
        number)."""
        return self.crossed_agents.sum(axis=-1)

    def total_apples(self) -> np.ndarray:
        """Int (E,): apples eaten in each env's episode, all agents."""
        return self.apples.sum(axis=-1)

    def rewards(self) -> np.ndarray:
        """float32 (T, E, N): env + culture reward, what REINFORCE maximises."""
        return self.env_rewards + self.culture_rewards


def inverse_cdf_sample(probs: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Actions a with cdf[a-1] <= u < cdf[a] (the smallest a with u < cdf[a]; the last action takes any rest).

    Args:
        probs: (..., A) probabilities.
        uniforms: (...) uniforms in [0, 1).
    """
    cdf = np.cumsum(probs, axis=-1, dtype=np.float64)
    return (cdf[..., :-1] <= uniforms[..., None]).sum(axis=-1).astype(np.int64)


def sample_runs(probs: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
    """Sample actions for R runs, each from its own generator.

    Args:
        probs: (R, B, N, A) probabilities.
        rngs: R generators; run r draws B * N uniforms.

    Returns:
        int64 (R, B, N).
    """
    runs, b, n = probs.shape[:3]
    uniforms = np.empty((runs, b, n))
    for r, rng in enumerate(rngs):
        rng.random(out=uniforms[r])
    return inverse_cdf_sample(probs, uniforms)


def _to_batch_major(obs: np.ndarray, runs: int) -> torch.Tensor:
    """(E, N, ...) env-major (e = r * B + b) -> (B, R * N, ...) for the policy."""
    e, n = obs.shape[:2]
    b = e // runs
    x = observations_tensor(obs)
    if runs == 1:
        return x
    return x.reshape(runs, b, n, *x.shape[2:]).transpose(0, 1).reshape(b, runs * n, *x.shape[2:])


@torch.no_grad()
def action_probs(
    policy: BatchedTeamPolicy,
    obs: np.ndarray,
    temperatures: torch.Tensor,
    runs: int,
    zero_logits: ZeroObservationLogits | None = None,
) -> np.ndarray:
    """Probabilities (R, B, N, A) of env observations (E, N, W, D) packed or (E, N, L, W, D) under per-member
    temperatures (M,).

    With ``zero_logits`` only the members that see something in at least one of their B envs go through the
    networks; the others (tagged in every env) take their network's logits of the all-zero observation from
    it. The same probabilities as the full forward up to float rounding (the grouped convolution sums in
    another order when it has fewer groups).
    """
    e, n = obs.shape[:2]
    b = e // runs
    device = policy.device
    batch = _to_batch_major(obs, runs)
    if zero_logits is None:
        logits = policy.forward_batch_major(batch.to(device))  # (B, M, A)
    else:
        logits = zero_logits.forward(batch)
    probs = torch.softmax(logits / temperatures.to(device).reshape(1, -1, 1), dim=-1).cpu().numpy()
    return probs.reshape(b, runs, n, -1).transpose(1, 0, 2, 3)


class ZeroObservationLogits:
    """A policy's logits of the all-zero observation (what every tagged agent sees), per network, computed
    once for the policy's current weights, and the forward that uses them.

    A tagged agent's observation is all zero for its whole tag time (25 steps in the paper's rules), and early
    in training most agent-steps are tagged: evaluating each network's all-zero input once per rollout and
    sending only the members that see something through the grouped networks removes most of the rollout's
    convolutions (exact maths; float rounding may differ in the last bits, see :func:`action_probs`).

    Args:
        policy: The policy; its weights must not change while this object is used (one rollout).
    """

    def __init__(self, policy: BatchedTeamPolicy) -> None:
        self.policy = policy
        device = policy.device
        view = (policy.view_width, policy.view_depth)
        if policy.in_layers <= 8:  # packed uint8, the Crossing's form: the logits its rollouts always used
            zeros = torch.zeros(1, policy.num_networks, *view, dtype=torch.uint8)
        else:  # no uint8 packing holds the layers; all-zero layers are the same observation
            zeros = torch.zeros(1, policy.num_networks, policy.in_layers, *view)
        networks = torch.arange(policy.num_networks, device=device)
        with torch.no_grad():
            self.logits = policy.forward_groups(zeros.to(device), networks)[0]  # (K, A)
        self.member_networks = torch.tensor(
            [policy.network_of(m) for m in range(policy.num_members)], dtype=torch.int64, device=device
        )
        self.member_logits = self.logits.index_select(0, self.member_networks)  # (M, A): each member's network

    @torch.no_grad()
    def forward(self, batch: torch.Tensor) -> torch.Tensor:
        """Logits (B, M, A) of batch-major observations (B, M, W, D) packed or (B, M, L, W, D) on the CPU."""
        members = batch.shape[1]
        active = batch.reshape(batch.shape[0], members, -1).any(dim=2).any(dim=0)  # (M,)
        device = self.policy.device
        if bool(active.all()):
            return self.policy.forward_batch_major(batch.to(device))
        logits = self.member_logits.unsqueeze(0).expand(batch.shape[0], -1, -1).clone()
        index = active.nonzero().squeeze(1)
        if len(index):
            seen = batch.index_select(1, index).to(device)
            index = index.to(device)
            logits[:, index] = self.policy.forward_groups(seen, self.member_networks.index_select(0, index))
        return logits


class _ZoneSetter:
    """Sets each env's target zone from its schedule before every step, touching only envs whose zone
    changes."""

    def __init__(
        self, env: Any, schedules: ZoneScheduleLike | Sequence[ZoneScheduleLike | None] | None, team: int
    ) -> None:
        self.env = env
        self.team = team
        self.single: ZoneScheduleLike | None = None
        self.per_env: list[ZoneScheduleLike | None] | None = None
        if schedules is None:
            return
        if hasattr(schedules, "zone_at"):
            self.single = schedules  # type: ignore[assignment]
        else:
            listed = list(schedules)  # type: ignore[arg-type]
            if len(listed) != env.num_envs:
                raise ValueError(
                    f"got {len(listed)} zone schedules for {env.num_envs} envs (give one per env or one)"
                )
            if all(s is listed[0] for s in listed):
                self.single = listed[0]
            else:
                self.per_env = listed
        self._current: list[Any] = []

    def apply(self, frame: int) -> None:
        if self.single is not None:
            zone = self.single.zone_at(frame)
            if frame == 0 or zone != self._current[0]:
                self.env.set_target_zone(zone, team=self.team)
                self._current = [zone]
            return
        if self.per_env is None:
            return
        wanted = [None if s is None else s.zone_at(frame) for s in self.per_env]
        groups: dict[Any, list[int]] = {}
        for e, zone in enumerate(wanted):
            if self.per_env[e] is None:
                continue
            if frame == 0 or zone != self._current[e]:
                groups.setdefault(_zone_key(zone), []).append(e)
        for _, envs in groups.items():
            self.env.set_target_zone(wanted[envs[0]], team=self.team, envs=envs)
        self._current = wanted


def _zone_key(zone: Zone | None) -> Any:
    return None if zone is None else (tuple(zone[0]), tuple(zone[1]))


def collect_rollout(
    env: Any,
    policy: BatchedTeamPolicy,
    temperatures: Sequence[float] | np.ndarray,
    rngs: Sequence[np.random.Generator],
    steps: int,
    culture: CultureCallable | Sequence[CultureCallable | None] | None = None,
    zone_schedules: ZoneScheduleLike | Sequence[ZoneScheduleLike | None] | None = None,
    *,
    team: int = 0,
    crossed_region: Zone | Literal[RegionDefault.GAME] = GAME_REGION,
    skip_tagged: bool = False,
    metric: SuccessMetric | None = None,
) -> Rollout:
    """Reset ``env`` and play ``steps`` steps in all its envs with one batched policy forward per step.

    Args:
        env: A batched sim (:class:`~ctma.sims.protocol.VecSim`: ``num_envs``, ``num_agents``,
            ``reset(packed=True)``, ``step(actions, packed=True)``, ``set_target_zone``) with E = R * B envs.
        policy: R * N members (run r's agent i is member r * N + i).
        temperatures: (R,) the softmax temperature of each run.
        rngs: R numpy Generators, one per run, for action sampling.
        steps: Steps to play (T).
        culture: ``culture(events, env_rewards) -> (E, N)`` for all envs, or one callable per run (applied to
            its B envs); None gives no shaped reward.
        zone_schedules: None (zones untouched), one schedule for every env, or one per env (None entries leave
            that env's zone alone). The zone of frame f is set before step f; frame 0's right after reset.
        team: The team whose target zone the schedules move.
        crossed_region: The region of the game's success metric when it counts inside one; unset: the game's
            own (the Crossing's: the paper's, map x >= 31 on food_d37).
        skip_tagged: Evaluate each network on the all-zero observation once and send only the members that
            see something through the networks (:class:`ZeroObservationLogits`).
        metric: The success metric the rollout counts (default: the game's, :func:`~ctma.eval.metrics.game_metric`
            of ``env`` over ``crossed_region``).

    Returns:
        The :class:`Rollout`.
    """
    runs = len(rngs)
    num_envs, num_agents = int(env.num_envs), int(env.num_agents)
    if runs < 1 or num_envs % runs:
        raise ValueError(f"{num_envs} envs cannot be split evenly between {runs} runs")
    if len(temperatures) != runs:
        raise ValueError(f"got {len(temperatures)} temperatures for {runs} runs")
    if policy.num_members != runs * num_agents:
        raise ValueError(
            f"the policy has {policy.num_members} members, expected runs * agents = {runs} * {num_agents}"
        )
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    per_run = num_envs // runs
    cultures = _per_run_cultures(culture, runs)
    member_temps = torch.as_tensor(
        np.repeat(np.asarray(temperatures, dtype=np.float64), num_agents), dtype=torch.float32
    ).to(policy.device)
    zones = _ZoneSetter(env, zone_schedules, team)
    if metric is None:
        metric = game_metric(env, crossed_region)
        assert metric is not None  # a zone or the game's own region: always a metric
    region = None if crossed_region is GAME_REGION else crossed_region
    metrics = EpisodeMetrics(num_envs, num_agents, region, metric=metric)
    zero_logits = ZeroObservationLogits(policy) if skip_tagged else None

    obs = env.reset(packed=True)
    check_sim_observations(env, policy, obs)
    reset_cultures(cultures)
    stored_obs = np.empty((steps, *obs.shape), dtype=obs.dtype)  # as the sim gives them (uint8: the Crossing)
    actions = np.empty((steps, num_envs, num_agents), dtype=np.int64)
    env_rewards = np.empty((steps, num_envs, num_agents), dtype=np.float32)
    culture_rewards = np.zeros((steps, num_envs, num_agents), dtype=np.float32)
    for t in range(steps):
        zones.apply(t)
        stored_obs[t] = obs
        probs = action_probs(policy, obs, member_temps, runs, zero_logits)
        act = sample_runs(probs, rngs).reshape(num_envs, num_agents)
        actions[t] = act
        result = env.step(act, packed=True)
        env_rewards[t] = result.rewards
        if cultures is not None:
            _apply_cultures(cultures, result.events, result.rewards, culture_rewards[t], per_run)
        metrics.update(result.rewards, result.events)
        obs = result.observations
    return Rollout(
        observations=stored_obs,
        actions=actions,
        env_rewards=env_rewards,
        culture_rewards=culture_rewards,
        crossed_agents=metrics.success_agents(),
        apples=metrics.apples_eaten(),
        temperatures=np.asarray(temperatures, dtype=np.float64).copy(),
        metric=metric,
    )


def check_sim_observations(env: Any, policy: BatchedTeamPolicy, obs: np.ndarray) -> None:
    """Raise a one-line ``ValueError`` naming the game if its sim's ``packed=True`` observations do not have the
    shapes its config declares (the policy's): ``(E, N, W, D)`` packed integers holding the layers, or
    ``(E, N, L, W, D)`` layers."""
    array = np.asarray(obs)
    layers, view = policy.in_layers, (policy.view_width, policy.view_depth)
    envs_agents = (int(env.num_envs), int(env.num_agents))
    capacity = packed_capacity(observations_tensor(array[:0]).dtype) if array.ndim == 4 else None
    packed_ok = array.ndim == 4 and capacity is not None and capacity >= layers and array.shape[2:] == view
    unpacked_ok = array.ndim == 5 and array.shape[2:] == (layers, *view)
    if array.shape[:2] == envs_agents and (packed_ok or unpacked_ok):
        return
    config = getattr(env, "config", None)
    name = type(env if config is None else config).__name__
    raise ValueError(
        f"{name}'s sim returned {array.dtype} observations {array.shape}, but the game declares {envs_agents[0]} "
        f"envs of {envs_agents[1]} agents seeing {layers} layers of a {view[0]}x{view[1]} view: with packed=True "
        f"a sim returns (E, N, W, D) integers (bit k = layer k; uint8 holds 8 layers, int16/int32/int64 more) or "
        "(E, N, L, W, D) layers"
    )


def reset_cultures(cultures: Any) -> None:
    """Tell stateful cultures (those with a ``reset()``) that new episodes start; pure ones need nothing."""
    for culture in cultures if isinstance(cultures, list) else [cultures]:
        reset = getattr(culture, "reset", None)
        if callable(reset):
            reset()


def _per_run_cultures(culture: Any, runs: int) -> list[CultureCallable | None] | None:
    if culture is None:
        return None
    if callable(culture):
        return [culture]
    listed = list(culture)
    if len(listed) != runs:
        raise ValueError(f"got {len(listed)} cultures for {runs} runs (give one callable, or one per run)")
    if all(c is None for c in listed):
        return None
    if all(c is listed[0] for c in listed):
        return [listed[0]]
    return listed


def _apply_cultures(
    cultures: list[CultureCallable | None],
    events: Any,
    rewards: np.ndarray,
    out: np.ndarray,
    per_run: int,
) -> None:
    if len(cultures) == 1:
        out[:] = cultures[0](events, rewards)  # type: ignore[misc]
        return
    for r, fn in enumerate(cultures):
        if fn is None:
            continue
        sl = slice(r * per_run, (r + 1) * per_run)
        out[sl] = fn(_events_of_envs(events, sl), rewards[sl])


def _events_of_envs(events: Any, envs: slice) -> Any:
    """The events of some envs: every per-env array field sliced, in the game's own events type (its ``FIELDS``,
    or a dataclass's fields)."""
    names = getattr(events, "FIELDS", None)
    if names is None and dataclasses.is_dataclass(events):
        names = [f.name for f in dataclasses.fields(events)]
    if names is None:
        raise TypeError(f"{type(events).__name__} lists no fields (FIELDS, or a dataclass) to split by run")
    return type(events)(**{name: getattr(events, name)[envs] for name in names})


class PolicyActor:
    """An evaluation actor: ``actor(obs (B, N, W, D) packed or (B, N, L, W, D)) -> actions (B, N)`` sampled
    from a policy.

    Sampling is stochastic from ``softmax(logits / temperature)`` (the original evaluated that way, at the
    checkpoint's training temperature), by inverse CDF from the actor's own numpy Generator.

    Args:
        policy: A policy with N members (one team).
        temperature: Softmax temperature.
        seed: Seed of the sampling stream (``ctma.seeding.numpy_rng(seed, "actor")``), or a Generator.
    """

    def __init__(
        self, policy: BatchedTeamPolicy, temperature: float = 1.0, seed: int | np.random.Generator = 0
    ) -> None:
        from ctma.seeding import numpy_rng

        if not temperature > 0:
            raise ValueError(f"temperature must be > 0, got {temperature!r}")
        self.policy = policy
        self.temperature = float(temperature)
        self.rng = seed if isinstance(seed, np.random.Generator) else numpy_rng(int(seed), "actor")
        self._temps = torch.full(
            (policy.num_members,), self.temperature, dtype=torch.float32, device=policy.device
        )

    def probs(self, packed_obs: np.ndarray) -> np.ndarray:
        """Action probabilities (B, N, A) of observations packed (B, N, W, D) or unpacked (B, N, L, W, D)."""
        obs = np.asarray(packed_obs)
        members = self.policy.num_members
        if obs.ndim not in (4, 5) or obs.shape[1] != members:
            raise ValueError(
                f"packed_obs must be observations (B, {members}, W, D) packed or (B, {members}, "
                f"{self.policy.in_layers}, W, D) unpacked, got {obs.dtype} {obs.shape}"
            )
        return action_probs(self.policy, obs, self._temps, 1)[0]

    def __call__(self, packed_obs: np.ndarray) -> np.ndarray:
        probs = self.probs(packed_obs)
        return inverse_cdf_sample(probs, self.rng.random(probs.shape[:-1]))
