"""Writing RGB frames as an animated GIF or an MP4, atomically: what any game's frames become on disk.

A game draws its own frames (a renderer registered for its sim, :mod:`ctma.sims.rendering`); this module only
writes them, so it knows no game. GIFs need imageio and pillow (installed with ctma); MP4s need imageio-ffmpeg,
the ``ctma[video]`` extra.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

VIDEO_EXTENSIONS = (".gif", ".mp4")
"""The file types :func:`write_video` writes."""


def check_video_path(path: str | os.PathLike[str]) -> Path:
    """Validate an output path for :func:`write_video` before any work is done.

    Returns:
        The path.

    Raises:
        ValueError: If the extension is not .gif or .mp4, the path is an existing directory, or it is an .mp4
            and imageio-ffmpeg is not installed (the ``ctma[video]`` extra).
    """
    out = Path(path)
    if out.is_dir():
        raise ValueError(f"output {str(out)!r} is a directory; give a file name ending in .gif or .mp4")
    suffix = out.suffix.lower()
    if suffix not in VIDEO_EXTENSIONS:
        raise ValueError(f"output {str(out)!r} must end in .gif or .mp4, got {suffix or 'no extension'!r}")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ValueError("writing .mp4 needs imageio-ffmpeg: pip install 'ctma[video]' (or write a .gif)")
    return out


def write_video(frames: Sequence[np.ndarray] | np.ndarray, path: str | os.PathLike[str], fps: float = 15) -> Path:
    """Write frames as an animated GIF or an MP4, atomically.

    The file is written to a temporary name in the same directory and renamed into place, so a reader never
    sees a half-written file and a failure leaves nothing behind. Missing parent directories are created.

    Args:
        frames: RGB uint8 images of one shape (H, W, 3).
        path: Output file; ``.gif`` (imageio + pillow) or ``.mp4`` (needs imageio-ffmpeg: ``ctma[video]``).
            In a GIF, identical consecutive frames are merged into one longer frame (same playing time) and
            the frame delay is rounded to 10 ms, the format's resolution.
        fps: Frames per second.

    Returns:
        The path written.

    Raises:
        ValueError: For no frames, frames of different shapes or not RGB uint8, a bad fps, or a bad path
            (see :func:`check_video_path`).
    """
    out = check_video_path(path)
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    stack = _stack_frames(frames)
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    # The temporary name keeps the extension: imageio picks the format from it.
    handle, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=suffix, dir=out.parent)
    os.close(handle)
    try:
        if suffix == ".gif":
            _write_gif(stack, tmp, fps)
        else:
            _write_mp4(stack, tmp, fps)
        os.chmod(tmp, _new_file_mode())  # mkstemp makes the file private (0600); give it the usual mode
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return out


def _new_file_mode() -> int:
    """The mode ``open()`` would give a new file: 0o666 less the process umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _stack_frames(frames: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    if len(frames) == 0:
        raise ValueError("no frames to write")
    shapes = {np.shape(f) for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"all frames must have the same shape, got {sorted(shapes)}")
    stack = np.asarray(frames)
    if stack.ndim != 4 or stack.shape[-1] != 3 or stack.dtype != np.uint8:
        raise ValueError(f"frames must be RGB uint8 images (H, W, 3), got {stack.shape[1:]} {stack.dtype}")
    return stack


def _write_gif(stack: np.ndarray, path: str, fps: float) -> None:
    import imageio.v3 as iio

    # GIF stores delays in whole 1/100 s (pillow takes ms and truncates), so round to the nearest 10 ms.
    # Pillow merges identical consecutive frames into one longer frame; the playing time stays the same.
    delay = max(10, 10 * round(100.0 / fps))
    iio.imwrite(path, stack, plugin="pillow", extension=".gif", duration=delay, loop=0)


def _write_mp4(stack: np.ndarray, path: str, fps: float) -> None:
    import imageio.v2 as imageio

    # H.264 with yuv420p needs even sides; pad by repeating the last row/column rather than rescaling.
    h, w = stack.shape[1:3]
    stack = np.pad(stack, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)), mode="edge")
    with imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, macro_block_size=2) as writer:
        for frame in stack:
            writer.append_data(frame)


__all__ = ["VIDEO_EXTENSIONS", "check_video_path", "write_video"]
