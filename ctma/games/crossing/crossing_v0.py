"""The Crossing as a PettingZoo environment, following PettingZoo's module conventions.

* :func:`parallel_env` — the ``ParallelEnv`` (the native form: the game steps all agents at once);
* :func:`env` — the AEC form with PettingZoo's default wrappers (order enforcing, action bounds);
* :func:`raw_env` — the AEC form without those wrappers.

All three take the same arguments. The module is versioned the PettingZoo way: ``metadata["name"]`` is
``"crossing_v0"`` and any change that alters what an agent can learn gets a new ``_v1`` module.

Each env wraps one game of the batched engine (:class:`~ctma.games.crossing.engine.CrossingVecEnv` with
``num_envs=1``); the rules are the engine's. For training many games at once use the engine directly.

Agents are ``"agent_0"`` .. ``"agent_{N-1}"`` in index order (the order in which the rules resolve moves).

* **Observations**: uint8 ``(7, view_width, view_depth)`` = ``[layer, lateral, depth]`` (layers food, us,
  them, walls, rivers, banned_zone, target_zone; lateral 0 is the agent's left; depth 0 is its own row).
* **Actions**: ``Discrete(8)``: 0 FORWARD, 1 RIGHT, 2 BACKWARD, 3 LEFT, 4 ROTATE_RIGHT, 5 ROTATE_LEFT,
  6 LASER, 7 NOOP. An agent left out of the action dict, or given ``None``, does NOOP.
* **Rewards**: the env reward only (+1 per apple, the river penalty); culture terms are added by learners from
  the infos.
* **Tagged agents stay in** ``agents``: while tagged out they observe all zeros and the game replaces their
  actions by NOOP; PettingZoo's "dead agent" removal is not used because the agent comes back.
* **Episode end**: terminations are always False (the game never ends by itself); every agent is truncated
  after ``max_cycles`` steps, after which ``agents`` is empty until the next ``reset``.
* **Infos**: one dict per agent with the same keys, types and shapes at every step (see :data:`INFO_KEYS`):

  - the state *after* the step, as the original implementation holds it: ``position`` (an ``(x, y)`` int
    pair, ``(-1, -1)`` while off the map), ``orientation`` (0 UP .. 3 LEFT) and ``in_play`` (bool). The step
    an agent is tagged shows ``(-1, -1)``; the step it respawns shows its spawn cell and the spawn
    orientation;
  - the events of the step: ``ate``, ``fired``, ``tagged``, ``in_target_zone``, ``in_banned_zone`` (bools),
    ``us_hits``, ``them_hits`` (ints: agents of its own / other teams its beam tagged) and ``ate_position``
    (the ``(x, y)`` of the apple it ate, ``(-1, -1)`` if it ate none; the paper's "crossed" metric counts an
    agent that ate inside the crossed region).

  These are the engine's :class:`~ctma.games.crossing.types.CrossingEvents` plus the state. The infos of
  ``reset`` have the same keys: spawn cells, no events, ``in_target_zone`` for the spawn cells.
* **Target zones**: ``target_zone=`` sets team 0's zone at the start of every episode, and
  ``reset(options={"target_zone": zone})`` for one episode; ``reset()`` never carries a zone over from the
  previous episode (unlike the original, whose zone list simply persisted). :meth:`CrossingParallelEnv.
  set_target_zone` moves a zone during an episode (it shows in observations and ``in_target_zone`` from the
  next step).
* **Seeding**: the Crossing has no randomness, so ``reset(seed=...)`` changes nothing; seed the action spaces
  to sample reproducible random actions.
* **Rendering**: ``render_mode="rgb_array"`` (an RGB frame), ``"ansi"`` (the map as text) or ``"human"`` (a
  matplotlib window, redrawn after every ``reset`` and ``step``; without a display it draws nothing and warns
  once).

Example:
    >>> from ctma.games.crossing import parallel_env
    >>> env = parallel_env(target_zone=((20, 1), (5, 5)))
    >>> observations, infos = env.reset()
    >>> observations, rewards, terminations, truncations, infos = env.step({a: 4 for a in env.agents})
    >>> infos["agent_0"]["position"], infos["agent_0"]["orientation"]
    ((0, 0), 1)
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from ctma.config import build
from ctma.games.crossing.config import NOOP, NUM_ACTIONS, NUM_LAYERS, CrossingConfig, RulesConfig, Zone
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.games.crossing.types import CrossingEvents

RENDER_FPS = 15
RENDER_MODES = ("rgb_array", "ansi", "human")

AgentID = str
ObsDict = dict[AgentID, np.ndarray]
InfoDict = dict[AgentID, dict[str, Any]]

OFF_MAP: tuple[int, int] = (-1, -1)
"""The position of an agent that is off the map (tagged out), as in the original."""

INFO_KEYS: tuple[str, ...] = (
    "position",
    "orientation",
    "in_play",
    "ate",
    "ate_position",
    "fired",
    "tagged",
    "in_target_zone",
    "in_banned_zone",
    "us_hits",
    "them_hits",
)
"""The keys of every agent's info dict, at reset and at every step."""


def make_config(
    config: CrossingConfig | None = None,
    rules: str | RulesConfig | None = None,
    target_zone: Zone | None = None,
    max_cycles: int | None = None,
    **overrides: Any,
) -> CrossingConfig:
    """Merge a base config with the env constructor's arguments, validating the result.

    Args:
        config: The base game (default ``CrossingConfig()``, the paper's).
        rules: ``"paper"``, ``"clean"`` or explicit flags; ``None`` keeps the config's.
        target_zone: Team 0's initial zone; ``None`` keeps the config's.
        max_cycles: Stored as ``episode_length``; ``None`` keeps the config's.
        **overrides: Other :class:`CrossingConfig` fields.

    Raises:
        ConfigError: Naming the bad field and the allowed values.
    """
    data = config.model_dump() if config is not None else {}
    data.update(overrides)
    if rules is not None:
        data["rules"] = rules
    if max_cycles is not None:
        data["episode_length"] = max_cycles
    merged = build(CrossingConfig, data)
    if target_zone is not None:
        zones = list(merged.target_zones or [None] * merged.num_teams)
        zones[0] = target_zone
        merged = build(CrossingConfig, {**merged.model_dump(), "target_zones": zones})
    return merged


class CrossingParallelEnv(ParallelEnv):
    """One Crossing game as a PettingZoo ``ParallelEnv`` (see the module docstring for the conventions).

    Args:
        config: The game; its ``episode_length`` is the default ``max_cycles``.
        max_cycles: Steps after which every agent is truncated (default: ``config.episode_length``). It is
            read at every step, so assigning ``env.max_cycles`` takes effect immediately.
        render_mode: ``None``, ``"rgb_array"``, ``"ansi"`` or ``"human"``.
        cell_size: Pixels per map cell in rendered frames (``rgb_array`` and ``human``).

    Raises:
        ValueError: For an unsupported ``render_mode`` or a non-positive ``max_cycles``.
    """

    metadata = {
        "name": "crossing_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        config: CrossingConfig | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        cell_size: int = 8,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}")
        self.config = config if config is not None else CrossingConfig()
        self.max_cycles = int(max_cycles if max_cycles is not None else self.config.episode_length)
        if self.max_cycles < 1:
            raise ValueError(f"max_cycles must be >= 1, got {max_cycles}")
        self.render_mode = render_mode
        self.cell_size = cell_size
        self.vec_env = CrossingVecEnv(1, config=self.config)
        self.possible_agents: list[AgentID] = [f"agent_{i}" for i in range(self.config.num_agents)]
        self.agents: list[AgentID] = []
        self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._team = self.config.team_of
        # Spaces are built once: PettingZoo requires the same object on every call (action-space seeding).
        obs_shape = (NUM_LAYERS, self.config.view_width, self.config.view_depth)
        self._observation_spaces = {
            a: spaces.Box(0, 1, obs_shape, dtype=np.uint8) for a in self.possible_agents
        }
        self._action_spaces = {a: spaces.Discrete(NUM_ACTIONS) for a in self.possible_agents}
        grid = self.config.grid
        self.state_space = spaces.Box(0, 1, (NUM_LAYERS, grid.width, grid.height), dtype=np.uint8)
        self._initial_zones = list(self.config.target_zones or [None] * self.config.num_teams)
        self._window: Any = None  # the human-mode window, opened by the first render
        self.num_cycles = 0

    # ------------------------------------------------------------------ PettingZoo API

    def observation_space(self, agent: AgentID) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: AgentID) -> spaces.Discrete:
        """The action space of ``agent`` (the same object on every call)."""
        return self._action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsDict, InfoDict]:
        """Start an episode: every agent at its spawn cell, all apples up, the constructor's target zones.

        The zones never carry over from the previous episode: ``reset()`` always restores the zones given to
        the constructor (the original kept whatever zone was last set; pass ``options={"target_zone":
        env.target_zone()}`` for that).

        Args:
            seed: Accepted for the API; the Crossing has no randomness.
            options: May hold ``"target_zone"``: team 0's zone for this episode (``None`` clears it). Other
                keys are ignored, as PettingZoo expects (its ``api_test`` passes options of its own).

        Returns:
            (observations, infos) for every agent.

        Raises:
            ValueError: For a zone outside the map.
        """
        options = options or {}
        zones = list(self._initial_zones)
        if "target_zone" in options:
            zones[0] = options["target_zone"]
        # Set before the engine's reset so that the first observation already shows the episode's zones.
        for team, zone in enumerate(zones):
            self.vec_env.set_target_zone(zone, team=team)
        observations = self.vec_env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self.num_cycles = 0
        infos = self._infos(events=None)
        if self.render_mode == "human":
            self.render()
        return self._split_observations(observations), infos

    def step(
        self, actions: dict[AgentID, Any]
    ) -> tuple[ObsDict, dict[AgentID, float], dict[AgentID, bool], dict[AgentID, bool], InfoDict]:
        """Advance the game by one step.

        Args:
            actions: Action (0..7) per agent; missing agents and ``None`` values do NOOP.

        Returns:
            (observations, rewards, terminations, truncations, infos), keyed by the agents of this step.

        Raises:
            RuntimeError: If called before ``reset`` or after the episode was truncated.
            ValueError: For an unknown agent or an action outside 0..7.
        """
        if not self.agents:
            raise RuntimeError("step() called with no agents: call reset() first (the episode has ended)")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"unknown agents in actions: {unknown}; agents are {self.possible_agents}")
        joint = np.full((1, len(self.possible_agents)), NOOP, dtype=np.int64)
        for agent, action in actions.items():
            if action is not None:
                joint[0, self._index[agent]] = _as_action(action, agent)
        result = self.vec_env.step(joint)
        self.num_cycles += 1
        agents = self.agents
        observations = self._split_observations(result.observations)
        rewards = {a: float(result.rewards[0, self._index[a]]) for a in agents}
        terminations = dict.fromkeys(agents, False)
        truncated = self.num_cycles >= self.max_cycles
        truncations = dict.fromkeys(agents, truncated)
        infos = self._infos(events=result.events)
        if truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | str | None:
        """Render the current state in the ``render_mode`` given to the constructor.

        Returns:
            ``rgb_array``: an RGB frame (H, W, 3) uint8; ``ansi``: the map as text (see
            :func:`~ctma.games.crossing.render.render_text`); ``human``: None, after drawing the frame in a
            window; no render mode: None, with a warning.
        """
        from ctma.games.crossing import render

        if self.render_mode is None:
            gymnasium.logger.warn(
                f"render() called without a render_mode; pass render_mode= one of {list(RENDER_MODES)}"
            )
            return None
        if self.render_mode == "ansi":
            return render.render_text(self.vec_env, 0)
        frame = render.render_frame(self.vec_env, 0, cell_size=self.cell_size)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = render.HumanWindow(title=self.metadata["name"], fps=RENDER_FPS)
        self._window.show(frame)
        return None

    def state(self) -> np.ndarray:
        """The whole map as uint8 (7, width, height) = [layer, x, y], seen from team 0.

        The layers are those of the observations (food, us = team 0's agents in play, them = other teams'
        agents in play, walls inside the map, rivers, banned zone, team 0's target zone), taken from the
        current state (after the last step, without the paper's observation staleness).
        """
        vec = self.vec_env
        state = np.zeros(self.state_space.shape, dtype=np.uint8)
        apples = vec.apple_cells[vec.apple_values[0] == 1]
        state[0, apples[:, 0], apples[:, 1]] = 1
        positions = vec.positions[0]
        for i, (x, y) in enumerate(positions):
            if x >= 0:
                state[1 if self._team[i] == 0 else 2, x, y] = 1
        state[3] = self.config.grid.walls
        state[4] = self.config.grid.rivers
        zone = vec.target_zone(0, team=0)
        if zone is not None:
            (zx, zy), (zw, zh) = zone
            state[6, zx : zx + zw, zy : zy + zh] = 1
        return state

    def close(self) -> None:
        """Close the human-mode window, if one was opened."""
        if self._window is not None:
            self._window.close()
            self._window = None

    # ------------------------------------------------------------------ Crossing extras

    def set_target_zone(self, zone: Zone | None, team: int = 0) -> None:
        """Move (or clear, with ``None``) a team's target zone from the next step on.

        Raises:
            ValueError: If the zone lies outside the map or the team is out of range.
        """
        self.vec_env.set_target_zone(zone, team=team)

    def target_zone(self, team: int = 0) -> Zone | None:
        """The target zone currently set for ``team``."""
        return self.vec_env.target_zone(0, team=team)

    # ------------------------------------------------------------------ internals

    def _split_observations(self, observations: np.ndarray) -> ObsDict:
        return {a: observations[0, i] for i, a in enumerate(self.possible_agents) if a in self.agents}

    def _infos(self, events: CrossingEvents | None) -> InfoDict:
        """Every agent's info: the state after the step plus the step's events (none at reset)."""
        vec = self.vec_env
        positions = vec.positions[0]  # (-1, -1) while out: the original's sentinel
        orientations = vec.orientations[0]
        in_play = vec.tag_counters[0] == 0
        infos: InfoDict = {}
        for agent in self.agents:
            i = self._index[agent]
            position = (int(positions[i, 0]), int(positions[i, 1]))
            info: dict[str, Any] = {
                "position": position,
                "orientation": int(orientations[i]),
                "in_play": bool(in_play[i]),
            }
            if events is None:
                zone = vec.target_zone(0, team=self._team[i])
                info.update(
                    ate=False,
                    ate_position=OFF_MAP,
                    fired=False,
                    tagged=False,
                    in_target_zone=zone is not None and _inside(position, zone),
                    in_banned_zone=False,
                    us_hits=0,
                    them_hits=0,
                )
            else:
                ate = bool(events.ate[0, i])
                # The engine's event position is the cell the agent stood on during the step: where it ate.
                cell = (int(events.position[0, i, 0]), int(events.position[0, i, 1]))
                info.update(
                    ate=ate,
                    ate_position=cell if ate else OFF_MAP,
                    fired=bool(events.fired[0, i]),
                    tagged=bool(events.tagged[0, i]),
                    in_target_zone=bool(events.in_target_zone[0, i]),
                    in_banned_zone=bool(events.in_banned_zone[0, i]),
                    us_hits=int(events.us_hits[0, i]),
                    them_hits=int(events.them_hits[0, i]),
                )
            infos[agent] = {key: info[key] for key in INFO_KEYS}
        return infos


def _as_action(action: Any, agent: AgentID) -> int:
    """``action`` as an int in 0..7, or a ValueError naming the agent."""
    value = np.asarray(action)
    if value.shape != () or value.dtype.kind not in "iu" or not 0 <= int(value) < NUM_ACTIONS:
        raise ValueError(f"action of {agent} must be an integer in 0..{NUM_ACTIONS - 1}, got {action!r}")
    return int(value)


def _inside(cell: tuple[int, int], zone: Zone) -> bool:
    (zx, zy), (zw, zh) = zone
    x, y = cell
    return zx <= x < zx + zw and zy <= y < zy + zh


def parallel_env(
    rules: str | RulesConfig | None = None,
    target_zone: Zone | None = None,
    max_cycles: int | None = None,
    render_mode: str | None = None,
    config: CrossingConfig | None = None,
    cell_size: int = 8,
    **overrides: Any,
) -> CrossingParallelEnv:
    """The Crossing as a PettingZoo ``ParallelEnv``.

    Args:
        rules: ``"paper"`` (the default of ``CrossingConfig``), ``"clean"`` or explicit :class:`RulesConfig`
            flags; ``None`` keeps the config's.
        target_zone: Team 0's target zone ((x, y), (w, h)) at the start of every episode; ``None`` keeps the
            config's (none by default).
        max_cycles: Steps per episode before every agent is truncated; ``None`` means the config's
            ``episode_length`` (500 by default).
        render_mode: ``None``, ``"rgb_array"``, ``"ansi"`` or ``"human"``.
        config: The base game; ``None`` means the paper's.
        cell_size: Pixels per map cell in rendered frames.
        **overrides: :class:`CrossingConfig` fields, e.g. ``num_agents=4`` or ``map="..."``.

    Raises:
        ConfigError: For a bad config field (the message names it and the allowed values).
        ValueError: For an unsupported ``render_mode``.
    """
    merged = make_config(config, rules=rules, target_zone=target_zone, max_cycles=max_cycles, **overrides)
    return CrossingParallelEnv(merged, render_mode=render_mode, cell_size=cell_size)


def raw_env(**kwargs: Any) -> AECEnv:
    """The Crossing as a PettingZoo AEC env without PettingZoo's default wrappers.

    Takes the arguments of :func:`parallel_env`. Agents act in index order and the game steps once all of them
    have acted.
    """
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The Crossing as a PettingZoo AEC env: :func:`raw_env` with PettingZoo's default checks.

    Takes the arguments of :func:`parallel_env`. Crossing-specific methods live on ``env.unwrapped`` (the
    :class:`CrossingParallelEnv`, e.g. ``env.unwrapped.set_target_zone``).
    """
    # Out-of-range actions are rejected at the agent that sent them, not at the joint step; the order
    # enforcer rejects step() before reset() (what pettingzoo's parallel_to_aec adds too).
    return wrappers.OrderEnforcingWrapper(wrappers.AssertOutOfBoundsWrapper(raw_env(**kwargs)))


__all__ = [
    "INFO_KEYS",
    "OFF_MAP",
    "CrossingParallelEnv",
    "env",
    "make_config",
    "parallel_env",
    "raw_env",
]
