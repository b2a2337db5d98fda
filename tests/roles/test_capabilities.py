"""What a role needs from a game (ctma.roles.capabilities): a pipeline that pairs a role with a game lacking one
of its capabilities is refused in one line before anything is written, on a test-defined grid game that is not
the Crossing; the Crossing accepts every built-in; docs/extending.md's table is the declarations'."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import Field

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.games.crossing.config import CrossingConfig
from ctma.pipeline import Pipeline, PipelineConfig
from ctma.pipeline.plan import check_roles
from ctma.report import game_line, gif_skipped, team_gif
from ctma.roles import Scout, register_role
from ctma.roles.base import make_role
from ctma.roles.capabilities import (
    CAPABILITIES,
    GRID,
    capability_table,
    check_pairing,
    doc_block,
    game_capabilities,
)
from ctma.roles.leaders import LeaderBase
from ctma.roles.world import SimSpec, WorldModel
from ctma.sims.protocol import make_vec_sim, register_game_config

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"
SIM_ID = "test-tiles-vec-v0"
TERRAIN = "test-tiles-terrain"
"""A capability of the test game's own, which no Crossing offers."""
MAP = "#######\n#..o..#\n#.....#\n#o...o#\n#######"


# ------------------------------------------------------------------ a minimal game that is not the Crossing


@dataclass(frozen=True)
class TilesMap:
    """The map, arrays ``[x, y]``."""

    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray

    def inside(self, x: int, y: int) -> bool:  # SimSpec reads it, though the protocol's MapLike has no such
        return 0 <= x < self.width and 0 <= y < self.height


class TilesConfig(StrictModel):
    """Tiles: agents step on a walled grid and eat the food they stand on."""

    vec_sim_id: ClassVar[str] = SIM_ID
    capabilities: ClassVar[frozenset[str]] = frozenset({TERRAIN})
    num_teams: ClassVar[int] = 1

    map: str = MAP
    num_agents: int = Field(2, ge=1)
    episode_length: int = Field(20, ge=1)
    view_width: ClassVar[int] = 10  # the shapes the learner sizes its networks by
    view_depth: ClassVar[int] = 20
    observation_layers: ClassVar[int] = 7
    num_actions: ClassVar[int] = 8

    @property
    def grid(self) -> TilesMap:
        chars = np.array([list(row) for row in self.map.splitlines()]).T
        return TilesMap(chars.shape[0], chars.shape[1], chars == "#", chars == "o")

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(1 + i, 1) for i in range(self.num_agents)]

    @property
    def team_of(self) -> list[int]:
        return [0] * self.num_agents


@dataclass
class TilesEvents:
    ate: np.ndarray
    position: np.ndarray
    in_target_zone: np.ndarray
    fired: np.ndarray


@dataclass
class TilesStep:
    observations: np.ndarray
    rewards: np.ndarray
    events: TilesEvents
    truncated: bool


class TilesVecEnv:
    """The batched game: observations are all zeros (uint8 (E, N, 10, 20)); actions 0..3 move, 4..7 stay."""

    num_teams = 1
    MOVES = np.array([(0, -1), (1, 0), (0, 1), (-1, 0)] + [(0, 0)] * 4)

    def __init__(self, num_envs: int, config: TilesConfig) -> None:
        self.config, self.num_envs, self.num_agents = config, int(num_envs), config.num_agents
        grid = config.grid
        self.width, self.height, self._walls = grid.width, grid.height, grid.walls
        self._zones: list[Any] = [None] * self.num_envs
        self.reset()

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.positions = np.broadcast_to(np.array(self.config.spawns), (self.num_envs, self.num_agents, 2)).copy()
        self.frame = 0
        return np.zeros((self.num_envs, self.num_agents, 10, 20), dtype=np.uint8)

    def step(self, actions: np.ndarray, packed: bool = False) -> TilesStep:
        target = self.positions + self.MOVES[np.asarray(actions)]
        blocked = self._walls[target[..., 0], target[..., 1]]
        self.positions = np.where(blocked[..., None], self.positions, target)
        ate = self.config.grid.apples[self.positions[..., 0], self.positions[..., 1]]
        self.frame += 1
        none = np.zeros_like(ate)
        events = TilesEvents(ate, self.positions.copy(), none, none)
        obs = np.zeros((self.num_envs, self.num_agents, 10, 20), dtype=np.uint8)
        return TilesStep(obs, ate.astype(np.float32), events, self.frame >= self.config.episode_length)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        for env in range(self.num_envs) if envs is None else np.atleast_1d(envs):
            self._zones[int(env)] = zone

    def target_zone(self, env_index: int = 0, team: int = 0) -> Any:
        return self._zones[env_index]


class TilesScout(Scout):
    """Knows the tiles' spawn and nothing else (a scout that needs nothing of a game)."""

    def explore(self, game: Any, seed: int | None = None, *, observer: Any = None) -> WorldModel:
        return WorldModel(TilesConfig().spawns, source=self.id)

    def build_sims(self, world_model: WorldModel, problem: Any = None) -> list[SimSpec]:
        return []


class TerrainLeader(LeaderBase):
    """A plugin leader that reads the tiles' own terrain: it declares it."""

    requires = frozenset({GRID, TERRAIN})

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        return np.zeros((self.num_envs, 4), dtype=np.int64)


@pytest.fixture(autouse=True)
def _the_test_plugins(monkeypatch: pytest.MonkeyPatch) -> None:
    """The game and its roles, registered through the public plugin API for each test only (the conformance
    tests of every registered role and sim never see them)."""
    for namespace in ("sim", "game", "scout", "leader"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    registry.register("sim", SIM_ID, TilesVecEnv, description="test tiles")
    register_game_config(TilesConfig, description="test tiles")
    register_role("scout", "test-tiles-scout")(TilesScout)
    register_role("leader", "test-terrain-leader")(TerrainLeader)


GAME_FREE_STRATEGIST = {
    "id": "fixed",
    "params": {"candidates": {"leaders": [{"id": "none"}], "followers": [{"id": "reinforce"}]}},
}


def tiles_config(**sections: Any) -> PipelineConfig:
    """A pipeline on the tiles with game-free roles in every slot, ``sections`` replacing some."""
    data: dict[str, Any] = {
        "game": {"sim": SIM_ID},
        "crossed_region": [[3, 0], [4, 5]],
        "scout": {"id": "test-tiles-scout"},
        "followers": [{"id": "reinforce", "name": "team"}],
        "leaders": [{"id": "none"}, {"id": "goal-straight", "name": "straight"}, {"id": "feedback", "train": {}}],
        "strategist": GAME_FREE_STRATEGIST,
        "baseline": {"episodes": 2, "steps": 10},
    }
    return PipelineConfig.model_validate({**data, **sections})


def crossing_only() -> list[tuple[str, str]]:
    """Every built-in (kind, id) whose needs, from its defaults, go beyond a grid."""
    rows = re.findall(r"^\| (\w+) \| `([\w-]+)` \| (.*?) \| (yes|no) \|$", capability_table(), flags=re.M)
    return [(kind, role_id) for kind, role_id, _, anywhere in rows if anywhere == "no"]


def slot(kind: str, role_id: str) -> dict[str, Any]:
    """The pipeline section that puts ``role_id`` in its kind's slot (first candidate for lists)."""
    params: dict[str, Any] = {}
    if role_id == "handoff":
        run = {"run_dir": "runs/nowhere"}
        params = {"first": run, "then": run}
    if role_id == "composed":
        params = {"policies": {"team": {"run_dir": "runs/nowhere"}}, "table": [{"agents": "all", "use": "team"}]}
    if kind == "follower":
        return {"followers": [{"id": role_id, "name": "candidate", "params": params}]}
    if kind == "leader":
        return {"leaders": [{"id": role_id, "name": "candidate"}]}
    return {kind: {"id": role_id}}


# ------------------------------------------------------------------ the tests


def test_the_games_declare_what_they_offer() -> None:
    assert game_capabilities(CrossingConfig()) == {
        GRID, "crossing-observations", "crossing-variants", "paper-trajectories"
    }
    assert game_capabilities(TilesConfig()) == {GRID, TERRAIN}

    class Bare:  # a game that declares nothing and has no map offers nothing
        vec_sim_id = "bare"

    assert game_capabilities(Bare()) == frozenset()


def test_every_capability_the_built_ins_need_is_in_the_vocabulary() -> None:
    needed = set(re.findall(r"`([\w-]+)`", "\n".join(line.split("|")[3] for line in
                                                     capability_table().splitlines()[2:])))
    assert needed and needed <= set(CAPABILITIES)


@pytest.mark.parametrize(("kind", "role_id"), crossing_only())
def test_a_crossing_only_built_in_on_another_game_is_refused_in_one_line_before_anything_is_written(
    kind: str, role_id: str, tmp_path: Path
) -> None:
    config = tiles_config(**slot(kind, role_id))
    run_dir = tmp_path / "run"
    with pytest.raises(ConfigError) as caught:
        Pipeline(config, run_dir)
    message = str(caught.value)
    assert "\n" not in message
    assert f"{kind} " in message and f"(id {role_id})" in message
    assert f"which game '{SIM_ID}' does not offer (it offers: {GRID}, {TERRAIN})" in message
    missing = re.search(r"needs '([\w-]+)'", message)
    assert missing and missing.group(1) in CAPABILITIES and missing.group(1) != GRID
    works = re.split(r"work with it: |with other params: ", message)[1].split(", ")
    assert not works[0].startswith("none registered")
    if "with other params" in message:  # fixed, with candidates that need nothing more
        assert kind == "strategist" and works == ["fixed"]
        works = []
    assert role_id not in works
    for other in works:  # each one named does work there
        check_pairing("x", kind, other, other, _built(kind, other), config.game, make_role)
    assert not run_dir.exists()


def _built(kind: str, role_id: str) -> Any:
    """The role ``role_id`` from its defaults, or, for one built only from trained teams, from their params."""
    if role_id == "split":
        return _split()
    if role_id in ("handoff", "composed"):
        return make_role(kind, role_id, slot(kind, role_id)["followers"][0]["params"])
    return make_role(kind, role_id)


def _split() -> Any:
    return make_role("follower", "split", {"parts": [{"run_dir": "runs/nowhere", "agents": list(range(10))}]})


def test_the_refusal_names_the_candidate_that_needs_it() -> None:
    with pytest.raises(ConfigError, match=r"^strategist: strategist 'fixed' \(id fixed\) needs "
                       r"'crossing-observations' \(.*\) for its candidate follower 'zone-seeking', which game"):
        # Candidates given in its params are the ones it chooses among (without, a pipeline hands it its own).
        fixed = {"candidates": {"leaders": [{"id": "none"}], "followers": [{"id": "zone-seeking"}]}}
        check_roles(tiles_config(strategist={"id": "fixed", "params": fixed}))


def test_game_free_built_ins_are_accepted_on_another_game(tmp_path: Path) -> None:
    Pipeline(tiles_config(), tmp_path / "run")  # builds the whole plan: nothing refused
    assert not (tmp_path / "run").exists()
    leaders = [{"id": i, "name": f"l{k}"} for k, i in enumerate(("none", "goal-straight", "goal-east-then-south",
                                                                  "trajectory", "drone", "feedback"))]
    check_roles(tiles_config(leaders=leaders))
    check_roles(tiles_config(leaders=[{"id": "trajectory", "params": {"waypoints": [[1, 1]],
                                                                       "durations": [10], "size": [2, 2]}}]))


def test_a_preset_makes_the_trajectory_leader_need_the_papers_trajectories() -> None:
    with pytest.raises(ConfigError, match=r"leaders\.0: leader 't8' \(id trajectory\) needs 'paper-trajectories'"
                       r" \(.*\) for its preset T8"):
        check_roles(tiles_config(leaders=[{"id": "trajectory", "name": "t8", "params": {"preset": "T8"}}]))


def test_the_crossing_accepts_every_built_in() -> None:
    for kind in ("scout", "follower", "leader", "strategist"):
        for role_id in registry.ids(kind):
            if not registry.spec(kind, role_id).entry_point.__module__.startswith("ctma."):
                continue
            if role_id in ("split", "handoff", "composed"):  # built only from trained teams: params checked apart
                role = _split() if role_id == "split" else make_role("follower", role_id, slot(
                    "follower", role_id)["followers"][0]["params"])
                check_pairing("x", kind, role_id, role_id, role, CrossingConfig(), make_role)
                continue
            check_roles(PipelineConfig.model_validate(slot(kind, role_id)))


def test_a_plugin_role_declaring_a_capability_the_game_lacks_is_refused(tmp_path: Path) -> None:
    plugin = {"leaders": [{"id": "test-terrain-leader", "name": "terrain"}]}
    check_roles(tiles_config(**plugin))  # the tiles offer its terrain
    with pytest.raises(ConfigError) as caught:
        Pipeline(PipelineConfig.model_validate(plugin), tmp_path / "run")
    assert str(caught.value).startswith(
        f"leaders.0: leader 'terrain' (id test-terrain-leader) needs '{TERRAIN}', which game 'crossing-vec-v0' "
        "does not offer (it offers: crossing-observations, crossing-variants, grid, paper-trajectories); "
        "leaders that work with it: "
    )
    assert "\n" not in str(caught.value) and not (tmp_path / "run").exists()


def test_a_role_that_declares_nothing_needs_nothing() -> None:
    assert TilesScout().requirements() == {}
    assert TerrainLeader().requirements() == {GRID: "", TERRAIN: ""}


def test_the_reinforce_follower_evaluates_a_game_without_the_papers_trajectories_in_its_goal_zone() -> None:
    goal = ((4, 1), (2, 2))
    sim = SimSpec(kind="follower_static", name="s", config=TilesConfig(), zones={"kind": "static", "zone": goal},
                  episode_length=20, goal=(4, 1), goal_zone=goal)
    follower = make_role("follower", "reinforce", sim_kinds=["follower_static"])
    config = follower.train_config([sim])  # type: ignore[attr-defined]
    assert config.crossed_region == goal
    assert config.evaluation.kind == "baseline" and config.evaluation.crossed_region == goal


def test_the_reinforce_follower_on_the_crossing_keeps_the_papers_evaluation() -> None:
    sim = SimSpec(kind="follower_static", name="s", config=CrossingConfig(episode_length=20),
                  zones={"kind": "static", "zone": ((20, 1), (5, 5))}, episode_length=20)
    follower = make_role("follower", "reinforce", sim_kinds=["follower_static"])
    config = follower.train_config([sim])  # type: ignore[attr-defined]
    assert config.evaluation is None and config.crossed_region == ((31, 0), (29, 20))


def test_another_games_gif_is_skipped_with_a_line_and_its_report_names_the_game(tmp_path: Path) -> None:
    from ctma.games.crossing.render import render_frame

    env = make_vec_sim(TilesConfig(), 1)
    reason = gif_skipped(env)
    assert reason is not None and reason.startswith(
        f"game `{SIM_ID}` has no renderer: register one with ctma.sims.rendering.register_renderer('{SIM_ID}', "
        "render) (games with one: "
    ) and "crossing-vec-v0" in reason
    assert gif_skipped(make_vec_sim(CrossingConfig(), 1)) is None
    leader = make_role("leader", "none")
    leader.reset(num_envs=1, env_config=TilesConfig())  # type: ignore[attr-defined]
    path = tmp_path / "team.gif"
    assert team_gif(leader, lambda obs: np.zeros(obs.shape[:2], dtype=np.int64), TilesConfig(), path) is None
    assert not path.exists()
    with pytest.raises(ValueError, match=f"^the Crossing's renderer cannot draw a {SIM_ID} sim: it lacks "):
        render_frame(env)  # type: ignore[arg-type]

    assert game_line(CrossingConfig()) == "map `food_d37`"
    assert game_line(TilesConfig()) == "map `<inline>`"
    assert game_line(type("Mapless", (), {"vec_sim_id": "mapless-v0", "map": None})()) == "game `mapless-v0`"


BEGIN = "<!-- capability table: generated by ctma.roles.capabilities.doc_block() -->"
END = "<!-- end of the capability table -->"


def test_the_table_in_docs_extending_is_the_declarations() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert BEGIN in text and END in text, f"{DOC.name} lost its generated capability table"
    body = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert body == doc_block(), (
        "docs/extending.md's capability table differs from the roles' declarations: paste "
        "`python -c 'from ctma.roles.capabilities import doc_block; print(doc_block())'` between its markers"
    )


def test_the_report_of_another_game_names_it_and_says_why_it_has_no_gif() -> None:
    from ctma.pipeline.results import Choice, LeadersResult, ScoutResult, StrategistResult
    from ctma.report import PipelineReport, pipeline_report

    row = {"crossed_mean": 0.0, "crossed_ci": 0.0, "apples_per_agent_mean": 1.0, "apples_per_agent_ci": 0.1,
           "episodes": 2, "steps": 10}
    report = pipeline_report(PipelineReport(
        config=tiles_config(),
        rows={"team": row, "temperature baseline": row},
        team="team",
        scout=ScoutResult.model_construct(goal=None, food_in_goal=0, apples_seen=3, cells_known=35, sims=[]),
        leaders=LeadersResult.model_construct(leaders={}),
        strategist=StrategistResult.model_construct(choice=Choice(leader="none", follower="team"), trained=False),
    ))
    assert "Actual game: map `<inline>`, rules `test-tiles-vec-v0`" in report
    assert f"No GIF: game `{SIM_ID}` has no renderer: register one with " in report
