"""The hooks a game declares for the core: its renderer (``ctma render``, ``record_episode``, the report's GIF) and
its cell bits (a scout's world model), tested with games defined here, registered as a plugin registers them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import imageio.v3 as iio
import numpy as np
import pytest
from pydantic import Field
from support.tiny_game import Board, OneTeamGame, Step

from ctma import registry
from ctma.cli import main
from ctma.eval.episodes import RandomActor, record_episode
from ctma.report import gif_skipped, team_gif
from ctma.roles.base import make_role
from ctma.roles.world import Cell, CellBits, WorldModel, default_cell_bits
from ctma.sims.protocol import make_vec_sim, register_game_config
from ctma.sims.rendering import register_renderer, render_frame, renderer_missing
from ctma.sims.zones import StaticZone

DOTS = "test-hooks-dots-vec-v0"
BLANK = "test-hooks-blank-vec-v0"
FLOOR, WALL, AGENT, ZONE, CLOCK = (10, 10, 10), (90, 90, 90), (200, 40, 40), (40, 200, 40), (250, 250, 250)
FOOD_BIT, WALL_BIT = 2, 4


# ------------------------------------------------------------------ two small games that are not the Crossing


class BlankConfig(OneTeamGame):
    """Dots without hooks: agents step on an open grid; no renderer, no cell bits."""

    vec_sim_id: ClassVar[str] = BLANK

    width: int = Field(8, ge=2)
    height: int = Field(4, ge=2)
    num_agents: int = Field(2, ge=1)
    episode_length: int = Field(30, ge=1)

    @property
    def grid(self) -> Board:
        walls = np.zeros((self.width, self.height), dtype=bool)
        walls[-1, 0] = True
        return Board(self.width, self.height, walls, np.zeros_like(walls))

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(i, self.height - 1) for i in range(self.num_agents)]


class DotsConfig(BlankConfig):
    """Dots: the same game with its hooks, a renderer (registered for its sim) and its cell bits."""

    vec_sim_id: ClassVar[str] = DOTS

    def cell_bits(self) -> CellBits:
        return CellBits(food=FOOD_BIT, wall=WALL_BIT, river=0)


@dataclass
class DotsEvents:
    ate: np.ndarray
    position: np.ndarray


class DotsVecEnv:
    """Actions 0..3 move north, east, south, west (clipped to the map), 4 stays."""

    MOVES = np.array([(0, -1), (1, 0), (0, 1), (-1, 0), (0, 0)])

    def __init__(self, num_envs: int, config: BlankConfig) -> None:
        self.config, self.num_envs, self.num_agents = config, int(num_envs), config.num_agents
        self.num_teams = 1
        self.zones: list[Any] = [None] * self.num_envs
        self.reset()

    def _observations(self) -> np.ndarray:
        return np.zeros((self.num_envs, self.num_agents, 3, 3), dtype=np.uint8)

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.positions = np.broadcast_to(np.array(self.config.spawns), (self.num_envs, self.num_agents, 2)).copy()
        self.frame = 0
        return self._observations()

    def step(self, actions: np.ndarray, packed: bool = False) -> Step:
        moved = self.positions + self.MOVES[np.asarray(actions)]
        limit = np.array([self.config.width - 1, self.config.height - 1])
        self.positions = np.clip(moved, 0, limit)
        self.frame += 1
        none = np.zeros((self.num_envs, self.num_agents), dtype=bool)
        events = DotsEvents(none, self.positions.copy())
        done = self.frame >= self.config.episode_length
        return Step(self._observations(), none.astype(np.float32), events, done)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        for env in range(self.num_envs) if envs is None else np.atleast_1d(envs):
            self.zones[int(env)] = zone

    def target_zone(self, env_index: int = 0, team: int = 0) -> Any:
        return self.zones[env_index]


def draw_dots(sim: DotsVecEnv, env_index: int, cell_size: int) -> np.ndarray:
    """The Dots renderer: floor, walls, the zone's cells, the agents, and a clock pixel row (frame count)."""
    width, height = sim.config.width, sim.config.height
    cells = np.zeros((height + 1, width, 3), dtype=np.uint8)  # [y, x], the clock row below the map
    cells[:height] = FLOOR
    cells[:height][sim.config.grid.walls.T] = WALL
    zone = sim.target_zone(env_index)
    if zone is not None:
        (x, y), (w, h) = zone
        cells[y : y + h, x : x + w] = ZONE
    for x, y in sim.positions[env_index]:
        cells[y, x] = AGENT
    cells[height, : sim.frame % (width + 1)] = CLOCK  # every frame of an episode differs
    return np.repeat(np.repeat(cells, cell_size, axis=0), cell_size, axis=1)


def _register() -> None:
    if DOTS in registry.ids("sim"):
        return
    for config_class in (DotsConfig, BlankConfig):
        register_game_config(config_class, description="a test's game")
        registry.register("sim", config_class.vec_sim_id, DotsVecEnv, description="a test's game")
    register_renderer(DOTS, draw_dots, description="the test's Dots frames")


_register()


def _cells(frame: np.ndarray, cell_size: int) -> np.ndarray:
    """A frame scaled back to one pixel per cell ([y, x, rgb])."""
    return frame[::cell_size, ::cell_size]


# ---------------------------------------------------------------------- a game with its renderer


def test_record_episode_draws_the_games_own_frames_with_its_zone_and_agents() -> None:
    game = DotsConfig()
    zone = ((2, 1), (3, 2))
    frames = record_episode(
        RandomActor(game.num_actions, seed=3), game, schedule=StaticZone(zone), steps=6, cell_size=2
    )
    assert len(frames) == 7  # the reset frame, then one per step
    first = _cells(frames[0], 2)
    assert first.shape == (game.height + 1, game.width, 3)
    assert (first[1:3, 2:5] == ZONE).all() and (first[0, 7] == WALL).all()  # the zone and the wall, as set
    assert [tuple(first[y, x]) for x, y in game.spawns] == [AGENT] * 2  # agents at their spawn cells
    # The same actor's actions replayed on a fresh sim put the agents where the last frame shows them.
    sim, actor = make_vec_sim(game, 1), RandomActor(game.num_actions, seed=3)
    obs = sim.reset()
    sim.set_target_zone(zone)
    for _ in range(6):
        obs = sim.step(actor(obs)).observations
    np.testing.assert_array_equal(frames[-1], draw_dots(sim, 0, 2))
    assert frames[-1].tobytes() == render_frame(sim, 0, 2).tobytes()


def test_ctma_render_writes_a_gif_of_a_registered_game(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "dots.gif"
    args = [
        "render",
        "--game",
        DOTS,
        "--zone",
        "1",
        "0",
        "--zone-size",
        "2",
        "2",
        "--actor",
        "random",
        "--steps",
        "5",
        "--every",
        "1",
        "--cell-size",
        "3",
        "--seed",
        "4",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"wrote {out}: 6 frames of 5 steps, static zone ((1, 0), (2, 2)), game `{DOTS}`, ")
    written = iio.imread(out, index=None)
    expected = record_episode(
        RandomActor(5, seed=4), DotsConfig(), schedule=StaticZone(((1, 0), (2, 2))), steps=5, cell_size=3
    )
    assert written.shape[0] == 6
    np.testing.assert_array_equal(written[..., :3], np.stack(expected))  # five colours: a GIF keeps them exact


def test_ctma_render_reads_the_game_from_a_config_files_game(tmp_path: Path) -> None:
    config = tmp_path / "team.yaml"
    config.write_text(f"name: team\ngame:\n  sim: {DOTS}\n  width: 5\n  height: 3\n")
    out = tmp_path / "dots.gif"
    assert (
        main(
            [
                "render",
                "--game",
                str(config),
                "--zone",
                "0",
                "0",
                "--zone-size",
                "1",
                "1",
                "--actor",
                "random",
                "--steps",
                "2",
                "--every",
                "1",
                "--cell-size",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert iio.imread(out, index=0).shape[:2] == (3 + 1, 5)  # the file's 5x3 map and the clock row


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--rules", "clean"], f"--rules sets the game's `rules` field (the Crossing's rule set): game `{DOTS}` has"),
        ([], f"--trajectory 8: the paper's T8 (on its 60x20 map) leaves the 8x4 map of game `{DOTS}`; give a "),
        (
            ["--zone", "0", "0", "--zone-size", "2", "2", "--actor", "zone-seeking"],
            "needs ",
        ),  # reads the Crossing's observations
        (
            ["--zone", "0", "0", "--zone-size", "2", "2", "--actor", "no-such-actor"],
            "is not an actor: use scripted, random or",
        ),
        (["--game", "nope-v0"], "--game nope-v0: unknown game id 'nope-v0'; registered game ids: "),
        (["--zone", "7", "3"], "(X and Y are the zone's north-west corner; the zone is 5x5, --zone-size)"),
    ],
)
def test_ctma_render_refuses_what_the_game_cannot_take_in_one_line(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.gif"
    assert main(["render", "--game", DOTS, *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ctma render: error: ") and "\n" not in err and message in err
    assert not out.exists()


# ---------------------------------------------------------------------- a game without one


def test_a_game_without_a_renderer_is_refused_in_one_line_before_playing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.gif"
    assert (
        main(
            [
                "render",
                "--game",
                BLANK,
                "--zone",
                "0",
                "0",
                "--zone-size",
                "2",
                "2",
                "--actor",
                "random",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith(
        f"ctma render: error: game `{BLANK}` has no renderer: register one with "
        f"ctma.sims.rendering.register_renderer('{BLANK}', render) (games with one: "
    )
    assert "\n" not in err and "crossing-vec-v0" in err and DOTS in err
    assert list(tmp_path.iterdir()) == []

    played = []

    def actor(obs: np.ndarray) -> np.ndarray:
        played.append(1)
        return np.zeros(obs.shape[:2], dtype=np.int64)

    with pytest.raises(ValueError, match=f"^game `{BLANK}` has no renderer: "):
        record_episode(actor, BlankConfig(), steps=3, path=tmp_path / "y.gif")
    assert not played and list(tmp_path.iterdir()) == []


def test_the_reports_gif_is_skipped_for_a_game_without_a_renderer(tmp_path: Path) -> None:
    sim = make_vec_sim(BlankConfig(), 1)
    assert gif_skipped(sim) == renderer_missing(BlankConfig()) and gif_skipped(sim) is not None
    assert gif_skipped(make_vec_sim(DotsConfig(), 1)) is None
    leader = make_role("leader", "none")
    leader.reset(num_envs=1, env_config=BlankConfig())  # type: ignore[attr-defined]
    path = tmp_path / "team.gif"
    assert team_gif(leader, RandomActor(5), BlankConfig(), path) is None and not path.exists()
    dots = DotsConfig(episode_length=4)
    leader.reset(num_envs=1, env_config=dots)  # type: ignore[attr-defined]
    assert team_gif(leader, RandomActor(5), dots, path, every=1) == path
    assert iio.imread(path, index=None).shape[0] == 4  # one frame after each step


def test_a_renderer_that_returns_no_rgb_image_is_named_in_one_line() -> None:
    sid = "test-hooks-grey-vec-v0"

    class GreyConfig(DotsConfig):
        vec_sim_id: ClassVar[str] = sid

    if sid not in registry.ids("sim"):
        registry.register("sim", sid, DotsVecEnv)
        register_renderer(sid, lambda sim, env, size: np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(ValueError, match=rf"^the renderer of game `{sid}` returned ndarray \(4, 4\) uint8: "):
        render_frame(make_vec_sim(GreyConfig(), 1))


# ---------------------------------------------------------------------- cell bits


def test_a_world_model_reads_the_cell_bits_its_game_declares() -> None:
    world = WorldModel.for_game(DotsConfig())
    assert world.bits == CellBits(food=FOOD_BIT, wall=WALL_BIT, river=0)
    world.record(np.array([[0, 0], [1, 0], [2, 0]]), np.array([FOOD_BIT, WALL_BIT, 1]), frame=0)
    assert [world.state_at(x, 0) for x in range(3)] == [Cell.APPLE, Cell.WALL, Cell.FLOOR]  # bit 1 is no food here
    with pytest.raises(ValueError, match="^game BlankConfig declares no cell bits: pass bits=CellBits"):
        WorldModel.for_game(BlankConfig())
    assert WorldModel.for_game(BlankConfig(), bits=world.bits).bits == world.bits


def test_a_world_model_without_a_game_reads_the_default_games_bits() -> None:
    from ctma.games.crossing.config import CrossingConfig
    from ctma.games.crossing.engine import FOOD, RIVER, WALL

    expected = CellBits(food=int(FOOD), wall=int(WALL), river=int(RIVER))
    assert CrossingConfig().cell_bits() == default_cell_bits() == expected
    assert WorldModel([(0, 0)]).bits == expected and WorldModel.for_game(CrossingConfig()).bits == expected
    saved = WorldModel([(0, 0)]).to_dict()
    assert "bits" not in saved and WorldModel.from_dict(saved).bits == expected  # saved files unchanged
