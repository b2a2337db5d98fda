"""Frames, video files, the scripted actors and the ``ctma render`` command."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from ctma.cli import main
from ctma.eval.episodes import record_episode
from ctma.games.crossing import parallel_env, render
from ctma.games.crossing.config import (
    FORWARD,
    LASER,
    NOOP,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_RIGHT,
    CrossingConfig,
)
from ctma.games.crossing.engine import TARGET, US, WALL, CrossingVecEnv
from ctma.games.crossing.render import (
    APPLE,
    BEAM,
    BEAM_ALPHA,
    FLOOR,
    MARKER,
    TEAM_COLOURS,
    ZONE,
    cell_slices,
    frame_shape,
    render_frame,
    write_video,
)
from ctma.games.crossing.scripted import RandomActor, ZoneSeekingActor
from ctma.sims.zones import paper_trajectory

CS = 8


def _centre(frame: np.ndarray, x: int, y: int) -> tuple[int, ...]:
    rows, cols = cell_slices(x, y, CS)
    return tuple(int(v) for v in frame[rows.start + CS // 2, cols.start + CS // 2])


def _step(vec: CrossingVecEnv, actions: dict[int, int]) -> None:
    joint = np.full((1, vec.num_agents), NOOP)
    for i, a in actions.items():
        joint[0, i] = a
    vec.step(joint)


# ---------------------------------------------------------------------- frames


def test_frame_shape_floor_walls_apples_and_agents() -> None:
    vec = CrossingVecEnv(1)
    frame = render_frame(vec, cell_size=CS)
    assert frame.dtype == np.uint8 and frame.shape == frame_shape(60, 20, CS) == (22 * CS, 62 * CS, 3)
    assert _centre(frame, 14, 5) == APPLE and _centre(frame, 56, 6) == APPLE  # apples are green
    r, g, b = APPLE
    assert g > 150 and g > 2 * r and g > 2 * b
    assert _centre(frame, 0, 0) == TEAM_COLOURS[0]  # agents are blue
    assert TEAM_COLOURS[0][2] > 200 > TEAM_COLOURS[0][0]
    assert _centre(frame, 30, 10) == FLOOR
    assert _centre(frame, -1, -1) == _centre(frame, 60, 20) == render.WALL  # the border ring
    # Facing UP: the marker is on the north side of the square.
    rows, cols = cell_slices(3, 0, CS)
    assert tuple(frame[rows.start + 1, cols.start + CS // 2]) == MARKER
    _step(vec, {3: ROTATE_RIGHT})
    frame = render_frame(vec, cell_size=CS)
    assert tuple(frame[rows.start + 1, cols.start + CS // 2]) == TEAM_COLOURS[0]
    assert tuple(frame[rows.start + CS // 2, cols.stop - 2]) == MARKER


def test_eaten_apple_disappears() -> None:
    vec = CrossingVecEnv(1, spawn_points=[(14, 4)], num_agents=1)
    _step(vec, {0: 2})  # BACKWARD while facing UP: south onto the apple at (14, 5)
    frame = render_frame(vec, cell_size=CS)
    assert vec.apple_values[0].min() < 1
    assert _centre(frame, 14, 5) == TEAM_COLOURS[0]
    _step(vec, {0: 2})
    assert _centre(render_frame(vec, cell_size=CS), 14, 5) == FLOOR


def test_tagged_agents_are_not_drawn_and_beams_are_yellow() -> None:
    vec = CrossingVecEnv(1, rules="clean")
    _step(vec, {0: ROTATE_RIGHT})
    _step(vec, {0: LASER})  # 5 x 20 beam east of agent 0: agents 1..9 are tagged
    assert (vec.positions[0, 1:] == -1).all()
    frame = render_frame(vec, cell_size=CS)
    assert _centre(frame, 0, 0) == TEAM_COLOURS[0]
    blend = (1 - BEAM_ALPHA) * np.array(FLOOR) + BEAM_ALPHA * np.array(BEAM)
    beam_floor = tuple(int(v) for v in np.rint(blend))
    for i in range(1, 10):
        assert _centre(frame, i, 0) == beam_floor  # beam over floor: the agent is gone
    r, g, b = beam_floor
    assert r > 2 * b and g > 2 * b
    assert _centre(frame, 21, 0) == FLOOR  # past the beam's 20 cells
    # The next step fires nothing: the overlay goes.
    _step(vec, {})
    assert _centre(render_frame(vec, cell_size=CS), 5, 0) == FLOOR


def test_zone_outline_is_green() -> None:
    zone = ((20, 1), (5, 5))
    vec = CrossingVecEnv(1, target_zones=[zone])
    frame = render_frame(vec, cell_size=CS)
    top, left = 2 * CS, 21 * CS  # north-west pixel of cell (20, 1)
    bottom, right = 7 * CS - 1, 26 * CS - 1  # south-east pixel of cell (24, 5)
    for row, col in ((top, left), (top, left + 17), (bottom, right), (top + 20, left), (top + 20, right),
                     (bottom, left + 3)):
        assert tuple(frame[row, col]) == ZONE
    assert _centre(frame, 22, 3) == FLOOR  # an outline, not a filled square
    assert tuple(frame[top - 1, left]) == FLOOR and tuple(frame[top, left - 1]) == FLOOR


def test_other_teams_get_other_colours() -> None:
    vec = CrossingVecEnv(1, num_agents=2, teams=[0, 1])
    frame = render_frame(vec, cell_size=CS)
    assert _centre(frame, 0, 0) == TEAM_COLOURS[0] and _centre(frame, 1, 0) == TEAM_COLOURS[1]


def test_render_frame_rejects_bad_arguments() -> None:
    vec = CrossingVecEnv(1)
    with pytest.raises(ValueError, match="cell_size"):
        render_frame(vec, cell_size=0)
    with pytest.raises(ValueError, match="env_index"):
        render_frame(vec, env_index=1)
    assert render_frame(vec, cell_size=1).shape == (22, 62, 3)


def test_parallel_env_render() -> None:
    par = parallel_env(render_mode="rgb_array", target_zone=((20, 1), (5, 5)))
    par.reset()
    par.step({a: ROTATE_RIGHT for a in par.agents})
    np.testing.assert_array_equal(par.render(), render_frame(par.vec_env, cell_size=8))
    with pytest.warns(UserWarning, match="render_mode"):
        assert parallel_env().render() is None  # no render_mode: warn and return None


# ---------------------------------------------------------------------- video files


def _distinct_frames(n: int) -> list[np.ndarray]:
    frames = []
    for k in range(n):
        frame = np.zeros((24, 40, 3), dtype=np.uint8)
        frame[:, : 8 * (k + 1)] = (200, 40 + 30 * k, 10)
        frames.append(frame)
    return frames


def test_gif_round_trip(tmp_path: Path) -> None:
    frames = _distinct_frames(5)
    out = write_video(frames, tmp_path / "sub" / "clip.gif", fps=10)
    assert out == tmp_path / "sub" / "clip.gif"
    read = iio.imread(out, index=None)
    assert read.shape[:3] == (5, 24, 40)
    assert np.abs(read[..., :3].astype(int) - np.stack(frames)).max() <= 8
    assert sorted(p.name for p in out.parent.iterdir()) == ["clip.gif"]  # no temporary left behind


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(stack: np.ndarray, path: str, fps: float) -> None:
        Path(path).write_bytes(b"half")
        raise OSError("disk full")

    import ctma.io.video as video  # the GIF writer is the core's, game-free

    monkeypatch.setattr(video, "_write_gif", broken)
    with pytest.raises(OSError, match="disk full"):
        write_video(_distinct_frames(2), tmp_path / "clip.gif")
    assert list(tmp_path.iterdir()) == []


def test_write_video_rejects_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        write_video(_distinct_frames(2), tmp_path / "clip.avi")
    with pytest.raises(ValueError, match="directory"):
        write_video(_distinct_frames(2), tmp_path)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "clip.gif")
    with pytest.raises(ValueError, match="same shape"):
        write_video([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8)], tmp_path / "clip.gif")
    assert list(tmp_path.iterdir()) == []


HAS_FFMPEG = importlib.util.find_spec("imageio_ffmpeg") is not None


@pytest.mark.skipif(HAS_FFMPEG, reason="imageio-ffmpeg is installed")
def test_mp4_without_ffmpeg_names_the_extra(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"ctma\[video\]"):
        write_video(_distinct_frames(2), tmp_path / "clip.mp4")


@pytest.mark.skipif(not HAS_FFMPEG, reason="needs imageio-ffmpeg")
def test_mp4_round_trip(tmp_path: Path) -> None:
    out = write_video(_distinct_frames(4), tmp_path / "clip.mp4")
    assert out.stat().st_size > 0


# ---------------------------------------------------------------------- episodes and actors


def test_record_episode_frame_selection(tmp_path: Path) -> None:
    frames = record_episode(RandomActor(seed=0), steps=10, every=3, path=tmp_path / "ep.gif", cell_size=2)
    assert len(frames) == 5  # reset, after steps 3, 6, 9 and the last (10)
    assert frames[0].shape == frame_shape(60, 20, 2)
    assert (tmp_path / "ep.gif").is_file()


def test_record_episode_follows_the_schedule() -> None:
    schedule = paper_trajectory("T8")
    frames = record_episode(RandomActor(seed=0), schedule=schedule, steps=250, every=250, cell_size=CS)
    first, last = cell_slices(15, 0, CS), cell_slices(55, 5, CS)
    assert tuple(frames[0][first[0].start, first[1].start]) == ZONE  # the first waypoint from the start
    # After step 250 the zone is the last waypoint (55, 5): its north-west pixel is green.
    assert tuple(frames[-1][last[0].start, last[1].start]) == ZONE
    assert tuple(frames[-1][first[0].start, first[1].start]) != ZONE


def _view(config: CrossingConfig) -> np.ndarray:
    """A packed view (1, 1, W, D) holding only the agent itself."""
    view = np.zeros((1, 1, config.view_width, config.view_depth), dtype=np.uint8)
    view[0, 0, config.view_width // 2, 0] = US
    return view


def test_zone_seeking_rules() -> None:
    config = CrossingConfig()
    me = config.view_width // 2
    actor = ZoneSeekingActor(config, seed=0, explore=0.0)
    ahead = _view(config)
    ahead[0, 0, me + 1, 6] |= TARGET
    assert actor(ahead)[0, 0] == FORWARD
    side = _view(config)
    side[0, 0, me + 4, 1] |= TARGET
    assert actor(side)[0, 0] == STEP_RIGHT
    beside = _view(config)
    beside[0, 0, me - 2, 0] |= TARGET
    assert actor(beside)[0, 0] == ROTATE_LEFT
    inside = _view(config)
    inside[0, 0, me, 0] |= TARGET
    assert actor(inside)[0, 0] == NOOP
    assert actor(np.zeros_like(inside))[0, 0] == NOOP  # out of play
    # No zone in sight: head east. After reset it faces UP, so it turns right, then walks.
    actor.reset()
    assert actor(_view(config))[0, 0] == ROTATE_RIGHT
    assert actor(_view(config))[0, 0] == FORWARD
    wall = _view(config)
    wall[0, 0, :, 1] |= WALL
    assert actor(wall)[0, 0] in (ROTATE_RIGHT, ROTATE_LEFT)  # the east wall: turn back west


def test_zone_seeking_actor_follows_t8_deterministically() -> None:
    def play(seed: int) -> tuple[list[np.ndarray], np.ndarray]:
        schedule = paper_trajectory("T8")
        vec = CrossingVecEnv(1)
        actor = ZoneSeekingActor(vec.config, seed=seed)
        packed = vec.reset(packed=True)
        actor.reset()
        history, in_zone = [], np.zeros(10)
        for frame in range(schedule.length):
            vec.set_target_zone(schedule.zone_at(frame))
            actions = actor(packed)
            history.append(actions)
            step = vec.step(actions, packed=True)
            packed = step.observations
            in_zone = step.events.in_target_zone[0]
        return history, in_zone

    first, in_zone = play(3)
    second, _ = play(3)
    np.testing.assert_array_equal(np.stack(first), np.stack(second))
    assert in_zone.sum() >= 7  # most followers end in the final zone
    assert not any((a == LASER).any() for a in first)


def test_random_actor() -> None:
    obs = np.zeros((3, 10, 10, 20), dtype=np.uint8)
    a, b = RandomActor(seed=4), RandomActor(seed=4)
    first = a(obs)
    assert first.shape == (3, 10) and first.dtype == np.int64 and first.min() >= 0 and first.max() <= 7
    np.testing.assert_array_equal(first, b(obs))
    assert not np.array_equal(a(obs), first)


# ---------------------------------------------------------------------- the command


def test_cli_render_writes_a_gif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "crossing.gif"
    assert main(["render", "--steps", "40", "--out", str(out)]) == 0
    assert len(iio.imread(out, index=None)) >= 2
    assert "wrote" in capsys.readouterr().out
    out2 = tmp_path / "static.gif"
    assert main(["render", "--zone", "20", "1", "--actor", "random", "--steps", "6", "--every", "1",
                 "--cell-size", "4", "--rules", "clean", "--out", str(out2)]) == 0
    assert iio.imread(out2, index=0).shape[:2] == (22 * 4, 62 * 4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--trajectory", "0"], "--trajectory must be 1..8"),
        (["--trajectory", "9"], "--trajectory must be 1..8"),
        (["--out", "crossing.png"], ".gif or .mp4"),
        (["--out", "{tmp}"], "is a directory"),
        (["--zone", "58", "0"], "outside"),
        (["--every", "0"], "--every must be"),
    ],
)
def test_cli_render_bad_input(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "x.gif")]
    assert main(["render", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("ctma render: error:")
    assert not (tmp_path / "x.gif").exists()
