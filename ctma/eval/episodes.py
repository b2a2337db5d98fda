"""The one episode loop: a batch of episodes of a sim, the target zones set before every step.

Evaluation (:func:`ctma.eval.protocol.run_case`), leader rollouts (:func:`ctma.eval.leader.rollout_leader`),
the pipeline report's GIF and :func:`record_episode` all play their episodes through :func:`play_episodes`;
they differ only in where the zones come from and in what they watch. One step of the loop::

    rows = zones(frame, events)       # int (E, 4) zone rows before step `frame` (None: zones left alone)
    set the rows that changed         # zones persist in a sim, so setting only changes is the same as always
    actions = actor(observations)     # (E, N) int, checked
    step = sim.step(actions)          # -> on_step(EpisodeStep(frame, rows, step))
    actor.after_step(step.events)     # only if the actor has it (an actor with per-agent state)

Zone sources: :func:`schedule_zones` (one schedule, the same zone in every env) and a leader's
``zone_array`` (any :class:`~ctma.roles.base.Leader`). The loop knows only :mod:`ctma.sims.protocol`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ctma.sims.protocol import Actor, SimStep, VecSim, zone_of_row

ZoneSource = Callable[[int, Any], np.ndarray]
"""``zones(frame, events) -> int (E, 4)`` zone rows ``(x, y, w, h)`` (``w = 0``: none) to set before step
``frame``; ``events`` are the previous step's (``None`` at frame 0)."""


class ZoneLeader(Protocol):
    """What evaluation needs of a leader (a :class:`~ctma.roles.base.Leader` has it; this layer sits below the
    roles and names none of them)."""

    def reset(
        self, problem: Any = None, *, num_envs: int | None = None, seed: int | None = None, env_config: Any = None
    ) -> None:
        """Start ``num_envs`` episodes toward ``problem``'s goal on the game ``env_config``."""
        ...

    def zone_array(self, frame: int, events: Any = None) -> np.ndarray:
        """Int (E, 4) zone rows before step ``frame``."""
        ...


class RandomActor:
    """Uniform random actions ``0..num_actions-1`` for any game, from its own seeded stream.

    Args:
        num_actions: The game's action count (its config's ``num_actions``).
        seed: Seed of the stream.

    Raises:
        ValueError: For ``num_actions < 1``.
    """

    def __init__(self, num_actions: int, seed: int = 0) -> None:
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1, got {num_actions}")
        self.num_actions = int(num_actions)
        self._rng = np.random.default_rng(seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Actions (E, N) int64 for observations whose first two axes are (E, N)."""
        return self._rng.integers(0, self.num_actions, size=np.shape(observations)[:2], dtype=np.int64)


@dataclass(frozen=True)
class EpisodeStep:
    """One step of a batch of episodes, as an observer of :func:`play_episodes` sees it.

    Attributes:
        frame: The step just taken (0-based).
        zones: The zone rows in effect during it (``None`` when the loop set no zones).
        result: What the sim's step returned (observations, rewards, events, truncated).
    """

    frame: int
    zones: np.ndarray | None
    result: SimStep


def schedule_zones(schedule: Any, num_envs: int) -> ZoneSource:
    """The zone source of a schedule (``zone_at(frame) -> Zone | None``): the same zone in every env."""
    rows = np.zeros((num_envs, 4), dtype=np.int64)

    def zones(frame: int, events: Any) -> np.ndarray:
        zone = schedule.zone_at(frame)
        if zone is None:
            rows[:] = 0
        else:
            (x, y), (w, h) = zone
            rows[:] = (x, y, w, h)
        return rows.copy()

    return zones


class _ZoneSetter:
    """Sets a sim's zones from rows, only where they changed since the last call."""

    def __init__(self, sim: VecSim, team: int) -> None:
        self.sim = sim
        self.team = team
        self.current: np.ndarray | None = None  # nothing set yet: the first rows are always set

    def __call__(self, rows: np.ndarray) -> None:
        if self.current is None:
            changed = np.ones(len(rows), dtype=bool)
        else:
            changed = np.any(rows != self.current, axis=1)
        if not changed.any():
            return
        if changed.all() and bool(np.all(rows == rows[0])):
            self.sim.set_target_zone(zone_of_row(rows[0]), team=self.team)
        else:
            for row in np.unique(rows[changed], axis=0):
                envs = np.nonzero(changed & np.all(rows == row, axis=1))[0]
                self.sim.set_target_zone(zone_of_row(row), team=self.team, envs=envs)
        self.current = rows.copy()


def play_episodes(
    sim: VecSim,
    actor: Actor,
    steps: int,
    *,
    zones: ZoneSource | None = None,
    zone_team: int = 0,
    seed: int | None = None,
    packed: bool = True,
    on_reset: Callable[[VecSim], None] | None = None,
    on_step: Callable[[EpisodeStep], None] | None = None,
    actor_name: str = "actor",
) -> None:
    """Play one episode of ``steps`` steps in each of the sim's envs, side by side.

    Args:
        sim: The batched sim (reset here).
        actor: ``actor(observations) -> actions (E, N) int``. If it has an ``after_step(events)`` method, that
            is called with every step's events before ``on_step`` (how an actor keeps per-agent state, e.g.
            :class:`~ctma.roles.handoff.HandoffActor`).
        steps: Steps per episode.
        zones: Where ``zone_team``'s zones come from (:data:`ZoneSource`); ``None`` leaves the sim's zones.
        zone_team: The team whose target zone moves.
        seed: Passed to the sim's reset.
        packed: Packed observations (the Crossing's bit-per-layer form) for the actor.
        on_reset: Called with the sim after its reset and after the first zones are set (before step 0).
        on_step: Called after every step with the :class:`EpisodeStep`.
        actor_name: How errors name the actor.

    Raises:
        ValueError: If ``steps < 1`` or the actor returns actions of another shape than (E, N).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    observations = sim.reset(seed=seed, packed=packed)
    expected = (sim.num_envs, sim.num_agents)
    set_zones = _ZoneSetter(sim, zone_team)
    rows = None
    events: Any = None  # the previous step's (none before step 0)
    if zones is not None:
        rows = zones(0, None)
        set_zones(rows)
    if on_reset is not None:
        on_reset(sim)
    after_step = getattr(actor, "after_step", None)
    for frame in range(steps):
        if zones is not None and frame > 0:
            rows = zones(frame, events)
            set_zones(rows)
        actions = np.asarray(actor(observations))
        if actions.shape != expected:
            raise ValueError(f"{actor_name} returned actions of shape {actions.shape}, expected {expected}")
        result = sim.step(actions, packed=packed)
        if after_step is not None:
            after_step(result.events)
        if on_step is not None:
            on_step(EpisodeStep(frame, rows, result))
        observations, events = result.observations, result.events


def record_episode(
    actor: Actor,
    config: Any = None,
    schedule: Any = None,
    steps: int | None = None,
    path: str | os.PathLike[str] | None = None,
    every: int = 1,
    *,
    fps: float = 15,
    cell_size: int = 8,
    team: int = 0,
    zones: ZoneSource | None = None,
) -> list[np.ndarray]:
    """Play one episode of a game with ``actor`` and return (and optionally write) its frames.

    The frames are drawn by the renderer the game registered (:func:`ctma.sims.rendering.render_frame`); a game
    with none is refused before anything is played.

    Args:
        actor: ``actor(packed_obs (1, N, W, D)) -> actions (1, N)``. If it has a ``reset()`` method, it is
            called after the env's reset.
        config: The game config (default: the default game's, :func:`ctma.sims.games.default_game`).
        schedule: A zone schedule (``zone_at(frame)``, ``length``; see :mod:`ctma.sims.zones`) moving
            ``team``'s zone: ``zone_at(f)`` is set before step f, as in the paper's loops. ``None`` keeps the
            config's zones.
        steps: Steps to play; default the schedule's length, else the config's ``episode_length``.
        path: If given, the frames are written there with :func:`ctma.io.video.write_video`.
        every: Keep every ``every``-th frame (the reset frame and the last frame are always kept).
        fps: Frames per second of the written video.
        cell_size: Pixels per cell.
        team: The team whose zone the schedule moves.
        zones: A zone source instead of ``schedule`` (e.g. a leader's ``zone_array``, reset for one env).

    Returns:
        The frames: the reset state, then the state after every ``every``-th step.

    Raises:
        ValueError: For non-positive ``steps`` or ``every``, a bad ``path``, both ``schedule`` and ``zones``,
            a game without a renderer, or actions of the wrong shape.
    """
    from ctma.io.video import check_video_path, write_video
    from ctma.sims.games import default_game
    from ctma.sims.protocol import make_vec_sim
    from ctma.sims.rendering import check_renderer, render_frame

    config = config if config is not None else default_game()
    check_renderer(config)
    if steps is None:
        steps = getattr(schedule, "length", None) or config.episode_length
    if steps < 1 or every < 1:
        raise ValueError(f"steps and every must be >= 1, got steps={steps}, every={every}")
    if schedule is not None and zones is not None:
        raise ValueError("give a schedule or a zone source, not both")
    if path is not None:
        check_video_path(path)  # fail before playing, not after
    frames: list[np.ndarray] = []

    def on_reset(sim: VecSim) -> None:
        reset = getattr(actor, "reset", None)
        if callable(reset):
            reset()
        frames.append(render_frame(sim, 0, cell_size))  # shows the first zone

    def on_step(step: EpisodeStep) -> None:
        done = step.frame + 1
        if done % every == 0 or done == steps:
            frames.append(render_frame(sim, 0, cell_size))

    sim = make_vec_sim(config, 1)
    source = schedule_zones(schedule, 1) if schedule is not None else zones
    play_episodes(sim, actor, steps, zones=source, zone_team=team, on_reset=on_reset, on_step=on_step)
    if path is not None:
        write_video(frames, path, fps=fps)
    return frames


__all__ = [
    "EpisodeStep",
    "RandomActor",
    "ZoneLeader",
    "ZoneSource",
    "play_episodes",
    "record_episode",
    "schedule_zones",
]
