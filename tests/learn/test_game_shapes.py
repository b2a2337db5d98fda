"""The learner takes its shapes from the game: layers, view, actions, agents and teams a game declares.

A test-defined game, *Beacon*, is brought in as a plugin author brings one (a sim and its config registered
through the registry, its shapes declared on the config, nothing in the learner overridden): each step every
agent sees one lit cell of one layer, which names the action that step rewards (+1, less ``|a - named| / A``
for any action a). A policy that reads its observation can learn it; one that ignores it picks the named action
``1 / num_actions`` of the time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import pytest
import torch

from ctma import registry
from ctma.config import StrictModel
from ctma.games.crossing.config import CrossingConfig
from ctma.learn import MultiRunTrainer, PaperLoopTrainer, game_network_sizes
from ctma.learn.networks import (
    MIN_VIEW_SIDE,
    PAPER_MIN_SIDE,
    BatchedTeamPolicy,
    PaperPolicy,
    feature_shape,
)
from ctma.sims.protocol import GameConfig, GameShapes, game_shapes, register_game_config

SIM_ID = "beacon-test-v0"


@dataclass(frozen=True)
class OpenMap:
    """A map without walls or food (Beacon has no map to speak of)."""

    width: int
    height: int

    @property
    def walls(self) -> np.ndarray:
        return np.zeros((self.width, self.height), dtype=bool)

    @property
    def apples(self) -> np.ndarray:
        return np.zeros((self.width, self.height), dtype=bool)


class BeaconConfig(StrictModel):
    """Beacon's config; its shapes are plain fields, unchecked here, so a test can declare bad ones."""

    vec_sim_id: ClassVar[str] = SIM_ID

    layers: Any = 3
    view_width: Any = 3
    view_depth: Any = 3
    actions: Any = 5
    num_agents: int = 2
    teams: list[int] | None = None
    episode_length: int = 16
    packing: Literal["bits", "layers"] = "bits"

    @property
    def observation_layers(self) -> Any:
        return self.layers

    @property
    def num_actions(self) -> Any:
        return self.actions

    @property
    def grid(self) -> OpenMap:
        return OpenMap(13, 5)

    @property
    def team_of(self) -> list[int]:
        return list(self.teams) if self.teams is not None else [0] * self.num_agents

    @property
    def num_teams(self) -> int:
        return max(self.team_of) + 1

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(i, 0) for i in range(self.num_agents)]


@dataclass
class BeaconEvents:
    ate: np.ndarray
    position: np.ndarray
    fired: np.ndarray

    FIELDS: ClassVar[tuple[str, ...]] = ("ate", "position", "fired")


@dataclass
class BeaconStep:
    observations: np.ndarray
    rewards: np.ndarray
    events: BeaconEvents
    truncated: bool


class BeaconVecEnv:
    """The batched Beacon. Packed observations are uint8 for up to 8 layers and uint16 beyond (the learner reads
    an unsigned packing through its signed type); ``packing="layers"`` hands out the unpacked layers instead."""

    def __init__(self, num_envs: int, config: BeaconConfig) -> None:
        self.config = config
        self.num_envs = int(num_envs)
        self.num_agents = config.num_agents
        self.num_teams = config.num_teams
        self.width, self.height = config.grid.width, config.grid.height
        self._zones: dict[int, Any] = {}
        self._rng = np.random.default_rng(0)
        self.frame = 0

    def observe(self, targets: np.ndarray, packed: bool) -> np.ndarray:
        """The observations naming ``targets`` (E, N): action a lights layer ``a % L`` at cell ``a // L``."""
        cfg = self.config
        layers = np.zeros((*targets.shape, cfg.layers, cfg.view_width, cfg.view_depth), dtype=np.uint8)
        cell = targets // cfg.layers
        layers[(*np.indices(targets.shape), targets % cfg.layers, cell // cfg.view_depth, cell % cfg.view_depth)] = 1
        if not packed or cfg.packing == "layers":
            return layers
        dtype = np.uint8 if cfg.layers <= 8 else np.uint16
        shifts = np.arange(cfg.layers, dtype=dtype).reshape(-1, 1, 1)
        return (layers.astype(dtype) << shifts).sum(axis=-3, dtype=dtype)

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.frame = 0
        self._targets = self._rng.integers(0, self.config.actions, size=(self.num_envs, self.num_agents))
        return self.observe(self._targets, packed)

    def step(self, actions: np.ndarray, packed: bool = False) -> BeaconStep:
        actions = np.asarray(actions)
        shape, count = (self.num_envs, self.num_agents), self.config.actions
        if actions.shape != shape or not 0 <= actions.min() <= actions.max() < count:
            raise ValueError(f"actions must be ints 0..{count - 1} of shape {shape}")
        # +1 for the named action, less the further off it is: a reward that varies within every episode.
        offset = np.abs(actions - self._targets) / self.config.actions
        rewards = ((actions == self._targets) - offset).astype(np.float32)
        position = np.zeros((self.num_envs, self.num_agents, 2), dtype=np.int64)
        events = BeaconEvents(actions == self._targets, position, np.zeros(rewards.shape, dtype=bool))
        self.frame += 1
        self._targets = self._rng.integers(0, self.config.actions, size=(self.num_envs, self.num_agents))
        done = self.frame >= self.config.episode_length
        return BeaconStep(self.observe(self._targets, packed), rewards, events, done)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        self._zones[team] = zone

    def target_zone(self, env_index: int = 0, team: int = 0) -> Any:
        return self._zones.get(team)


@pytest.fixture(autouse=True)
def beacon(monkeypatch: pytest.MonkeyPatch) -> None:
    """Beacon registered as a plugin registers a game, into copies of the registry's tables (gone after)."""
    registry.namespaces()
    for namespace in ("sim", "game"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    registry.register("sim", SIM_ID, BeaconVecEnv, description="Beacon (tests/learn/test_game_shapes.py)")
    register_game_config(BeaconConfig, description="Beacon (tests/learn/test_game_shapes.py)")


def greedy_accuracy(trainer: MultiRunTrainer, config: BeaconConfig) -> float:
    """How often run 0's most likely action is the rewarded one, over every action's observation."""
    targets = np.repeat(np.arange(config.actions)[:, None], config.num_agents, axis=1)  # (A, N)
    probs = trainer.actor(0, temperature=1.0).probs(BeaconVecEnv(1, config).observe(targets, packed=True))
    assert probs.shape == (config.actions, config.num_agents, config.actions)
    return float((probs.argmax(-1) == targets).mean())


# (view, layers, actions, packing, agents, teams): every view, layer count and action count of the brief.
SHAPES = [
    ((3, 3), 3, 5, "bits", 2, None),
    ((5, 5), 5, 21, "bits", 1, None),
    ((7, 7), 12, 5, "bits", 3, [0, 1, 1]),
    ((13, 13), 12, 21, "layers", 2, [0, 1]),
    ((3, 13), 5, 21, "layers", 4, [0, 1, 2, 0]),
    ((7, 7), 3, 5, "layers", 2, None),
]


@pytest.mark.parametrize(("view", "layers", "actions", "packing", "agents", "teams"), SHAPES)
def test_the_trainer_takes_the_games_shapes(
    view: tuple[int, int], layers: int, actions: int, packing: str, agents: int, teams: list[int] | None
) -> None:
    config = BeaconConfig(
        layers=layers, view_width=view[0], view_depth=view[1], actions=actions, num_agents=agents, teams=teams,
        packing=packing,
    )
    trainer = MultiRunTrainer([3, 4], {"gamma": 0.0, "lr": 0.01}, env=config, steps=8, envs_per_run=2)
    policy = trainer.policy
    assert (policy.in_layers, policy.num_actions, policy.view_width, policy.view_depth) == (layers, actions, *view)
    before = [p.detach().clone() for _, p in policy.stacked_parameters()]
    history = trainer.train(2)
    for metrics in history[-1]:
        assert np.isfinite(metrics["loss"]).all() and np.isfinite(metrics["grad_norm"]).all()
        assert len(metrics["loss"]) == agents  # one network per agent, whatever the teams
    changed = [not torch.equal(b, p) for b, (_, p) in zip(before, policy.stacked_parameters(), strict=True)]
    assert any(changed)
    rollout = trainer.last_rollout
    assert rollout is not None and rollout.actions.max() < actions
    expected = np.uint8 if packing == "layers" or layers <= 8 else np.uint16  # stored as the sim gave them
    assert rollout.observations.dtype == expected
    probs = trainer.actor(1).probs(rollout.observations[-1])  # every env's last observations, run 1's networks
    assert probs.shape == (2 * 2, agents, actions)
    np.testing.assert_allclose(probs.sum(-1), 1.0, rtol=1e-5)


@pytest.mark.parametrize(
    ("view", "layers", "actions"), [((3, 3), 3, 5), ((7, 7), 12, 5), ((5, 5), 5, 21)]
)
def test_reinforce_learns_a_signal_the_game_shows(view: tuple[int, int], layers: int, actions: int) -> None:
    config = BeaconConfig(layers=layers, view_width=view[0], view_depth=view[1], actions=actions, num_agents=2)
    trainer = MultiRunTrainer([0], {"gamma": 0.0, "lr": 0.01}, env=config, steps=16, envs_per_run=4)
    before = greedy_accuracy(trainer, config)
    trainer.train(25)
    after = greedy_accuracy(trainer, config)
    assert after >= before + 0.3 and after >= 0.4, (before, after)


@pytest.mark.parametrize("packing", ["bits", "layers"])
def test_the_batched_trainer_is_the_per_agent_loop_on_a_small_view_and_a_wide_packing(packing: str) -> None:
    """The adapted network (conv2 at stride 1 along sides under 8 cells) and 12 layers (packed in uint16, or
    unpacked) give the batched trainer the reference loop's parameters: the same maths through both code paths.

    (Beacon's single lit cell leaves many weights a gradient that is exactly 0 in exact arithmetic; along an odd
    side of 9 or more, where the paper's stride-2 conv2 never reads the far padding, both loops compute rounding
    noise there, which Adam turns into steps of about lr: the comparison holds on such a game only to lr.)"""
    config = BeaconConfig(
        layers=12, view_width=5, view_depth=7, actions=5, num_agents=2, episode_length=10, packing=packing
    )
    fast = MultiRunTrainer([7], {"gamma": 0.5}, env=config, steps=10)
    slow = PaperLoopTrainer(7, {"gamma": 0.5}, env=config, steps=10)
    for _ in range(2):
        fast_metrics, slow_metrics = fast.train_episode()[0], slow.train_episode()
        assert fast_metrics["env_reward"] == slow_metrics["env_reward"]  # the same actions sampled
        np.testing.assert_allclose(fast_metrics["loss"], slow_metrics["loss"], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(fast_metrics["grad_norm"], slow_metrics["grad_norm"], rtol=1e-4, atol=1e-4)
    for i, reference in enumerate(slow.policies):
        for name, value in reference.state_dict().items():
            torch.testing.assert_close(fast.policy.network_state_dict(i)[name], value, rtol=1e-5, atol=1e-5)


def test_the_pipeline_trains_a_7x7_view_game() -> None:
    """The reported crash: a third-party game (2 agents, a 13x5 map, a 7x7 view, 7 actions) through
    ``ctma.training.build_trainer``, the step the pipeline's followers train with, named by its sim's id."""
    from ctma.training import TrainConfig, build_trainer

    config = TrainConfig(
        env={"sim": SIM_ID, "layers": 4, "view_width": 7, "view_depth": 7, "actions": 7, "num_agents": 2},
        episodes=2,
        steps=6,
        crossed_region=((0, 0), (13, 5)),
    )
    trainer = build_trainer(config)
    assert (trainer.policy.view_width, trainer.policy.view_depth, trainer.policy.num_actions) == (7, 7, 7)
    metrics = trainer.train_episode()
    assert np.isfinite(metrics[0]["loss"]).all()
    # The original failure was a batch of one in train mode: the reference network takes it too.
    reference = PaperPolicy(0, in_layers=4, num_actions=7, view_width=7, view_depth=7).train()
    assert reference(torch.rand(1, 4, 7, 7)).shape == (1, 7)


def test_a_crossing_game_declares_the_crossings_shapes() -> None:
    config = CrossingConfig(view_width=9, view_depth=12)
    assert isinstance(config, GameConfig)
    assert game_shapes(config) == GameShapes(
        observation_layers=7, view_width=9, view_depth=12, num_actions=8, num_agents=10, num_teams=1
    )
    assert game_network_sizes(config) == {"in_layers": 7, "num_actions": 8, "view_width": 9, "view_depth": 12}


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"layers": 0}, r"BeaconConfig declares observation_layers = 0: it must be an integer >= 1"),
        ({"view_width": -1}, r"BeaconConfig declares view_width = -1: it must be an integer >= 1"),
        ({"actions": 1}, r"BeaconConfig declares num_actions = 1: it must be an integer >= 2"),
        ({"view_depth": 2.5}, r"BeaconConfig declares view_depth = 2\.5: it must be an integer"),
        ({"view_width": 2}, r"BeaconConfig: a 2x3 view is too small for the paper's network: .* from 3x3 up"),
    ],
)
def test_bad_shapes_a_game_declares_are_refused_in_one_line(fields: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message) as error:
        MultiRunTrainer([0], env=BeaconConfig(**fields), steps=4)
    assert "\n" not in str(error.value)


def test_a_game_that_declares_no_shapes_is_told_what_to_declare() -> None:
    class Undeclared:
        num_envs, num_agents, num_teams = 1, 2, 1

    with pytest.raises(ValueError, match=r"Undeclared does not declare observation_layers .*num_actions") as error:
        MultiRunTrainer([0], env=Undeclared(), steps=4)
    assert "\n" not in str(error.value)


def test_every_view_from_3x3_keeps_two_positions_per_side_and_larger_sides_keep_the_papers_network() -> None:
    for width in range(MIN_VIEW_SIDE, 21):
        for depth in (MIN_VIEW_SIDE, 7, PAPER_MIN_SIDE, 20):
            w, d = feature_shape(width, depth)
            assert w >= 2 and d >= 2, (width, depth)
            if width >= PAPER_MIN_SIDE:
                assert w == (width // 2) - 2  # conv2 halves, conv3 takes 2 off: the paper's stack
    assert feature_shape(10, 20) == (3, 8)
    with pytest.raises(ValueError, match=r"a 10x2 view is too small .* views from 3x3 up"):
        feature_shape(10, 2)


@pytest.mark.parametrize(
    ("sizes", "message"),
    [
        ({"in_layers": 0}, r"in_layers must be an integer >= 1"),
        ({"num_actions": 1}, r"num_actions must be an integer >= 2"),
        ({"view_width": 0}, r"a 0x20 view is too small"),
    ],
)
def test_the_network_refuses_sizes_it_cannot_take_in_one_line(sizes: dict[str, int], message: str) -> None:
    for build in (lambda: BatchedTeamPolicy(2, **sizes), lambda: PaperPolicy(0, **sizes)):  # type: ignore[arg-type]
        with pytest.raises(ValueError, match=message) as error:
            build()
        assert "\n" not in str(error.value)


def test_observations_the_policy_cannot_read_are_refused_in_one_line() -> None:
    policy = BatchedTeamPolicy(1, in_layers=12, view_width=5, view_depth=5)
    with pytest.raises(ValueError, match=r"packed torch.uint8 observations hold 8 layers, the policy takes 12"):
        policy.forward_batch_major(torch.zeros(1, 1, 5, 5, dtype=torch.uint8))
    with pytest.raises(ValueError, match=r"observations have 7 layers, the policy takes 12"):
        policy.forward_batch_major(torch.zeros(1, 1, 7, 5, 5))
    with pytest.raises(ValueError, match=r"packed \(uint8, int16|int16, int32 or int64"):
        policy.forward_batch_major(torch.zeros(1, 1, 5, 5))


def test_packed_and_unpacked_observations_give_the_same_logits() -> None:
    for layers, dtype in ((5, torch.uint8), (12, torch.int16), (12, torch.uint16), (40, torch.int64)):
        policy = BatchedTeamPolicy(3, seed=2, in_layers=layers, num_actions=6, view_width=4, view_depth=6)
        unpacked = torch.randint(0, 2, (2, 3, layers, 4, 6), dtype=torch.int64)
        packed = (unpacked << torch.arange(layers).reshape(-1, 1, 1)).sum(dim=2)
        if dtype == torch.uint16:
            packed = packed.to(torch.int32).to(torch.uint16)
        else:
            packed = packed.to(dtype)
        torch.testing.assert_close(
            policy.forward_batch_major(packed), policy.forward_batch_major(unpacked.float()), rtol=1e-5, atol=1e-6
        )


def test_a_shipped_policy_of_another_game_rebuilds_with_its_shapes() -> None:
    """A team's tensor file holds no layer or action count: they are read back from the parameters' shapes."""
    from ctma.teams.spec import networks_spec, policy_from_tensors, policy_tensors

    policy = BatchedTeamPolicy(2, seed=5, in_layers=12, num_actions=21, view_width=7, view_depth=5)
    rebuilt = policy_from_tensors(policy_tensors(policy), networks_spec(policy, "0" * 64))
    assert (rebuilt.in_layers, rebuilt.num_actions) == (12, 21)
    obs = torch.randint(0, 2**12, (3, 2, 7, 5), dtype=torch.int16)
    torch.testing.assert_close(rebuilt.forward_batch_major(obs), policy.forward_batch_major(obs))


def test_per_run_cultures_read_another_games_events() -> None:
    seen: list[tuple[str, tuple[int, ...]]] = []

    def culture(tag: str) -> Any:
        def reward(events: BeaconEvents, env_rewards: np.ndarray) -> np.ndarray:
            assert isinstance(events, BeaconEvents)
            seen.append((tag, events.ate.shape))
            return np.zeros_like(env_rewards)

        return reward

    trainer = MultiRunTrainer([1, 2], env=BeaconConfig(), steps=3, envs_per_run=2, culture=[culture("a"), culture("b")])
    trainer.train_episode()
    assert seen[:2] == [("a", (2, 2)), ("b", (2, 2))]


def test_a_mapping_naming_its_sim_trains_that_game() -> None:
    trainer = MultiRunTrainer([0], env={"sim": SIM_ID, "view_width": 5, "view_depth": 4, "actions": 6}, steps=3)
    assert isinstance(trainer.env.config, BeaconConfig) and trainer.env.config.episode_length == 3
    assert (trainer.policy.view_width, trainer.policy.view_depth, trainer.policy.num_actions) == (5, 4, 6)


class Misdeclared(BeaconVecEnv):
    """A sim whose observations have one layer more than its config declares."""

    def observe(self, targets: np.ndarray, packed: bool) -> np.ndarray:
        layers = super().observe(targets, packed=False)
        return np.concatenate([layers, layers[:, :, :1]], axis=2)


def test_a_sim_whose_observations_contradict_its_declared_shapes_is_named_in_one_line() -> None:
    config = BeaconConfig(layers=3, view_width=4, view_depth=4, actions=5)
    trainer = MultiRunTrainer([0], env=Misdeclared(1, config), steps=2)
    message = r"BeaconConfig's sim returned uint8 observations \(1, 2, 4, 4, 4\), .* 3 layers of a 4x4 view"
    with pytest.raises(ValueError, match=message) as error:
        trainer.train_episode()
    assert "\n" not in str(error.value)
