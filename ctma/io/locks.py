"""Exclusive locks on run directories, so that two processes never write one directory at once.

The lock is a :class:`filelock.FileLock` on ``DIR/.ctma.lock``: an ``fcntl`` lock the kernel drops when the
holding process ends in any way, SIGKILL included, so a killed run never leaves its directory locked. A
second process asking for a held lock is refused at once with :class:`RunDirInUseError` (no waiting). Within
one process the lock is re-entrant, so a function that locks a directory may call another that does.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

from ctma.io.errors import RunDirError

LOCK_NAME = ".ctma.lock"

_held: dict[str, tuple[FileLock, int]] = {}


class RunDirInUseError(RunDirError):
    """Another process holds the run directory's lock."""


@contextmanager
def lock_run_dir(path: str | Path) -> Iterator[Path]:
    """Hold the exclusive lock of the directory ``path`` (created if missing) for the ``with`` block.

    Raises:
        RunDirInUseError: If another process holds it.
    """
    path = Path(path)
    key = str(path.resolve())
    if key in _held:
        lock, depth = _held[key]
        _held[key] = (lock, depth + 1)
        try:
            yield path
        finally:
            lock, depth = _held[key]
            _held[key] = (lock, depth - 1)
        return
    path.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(path / LOCK_NAME), timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise RunDirInUseError(
            f"{str(path)!r} is in use by another ctma process (it holds {LOCK_NAME}); wait until it ends, "
            "or use another directory"
        ) from None
    _held[key] = (lock, 1)
    try:
        yield path
    finally:
        del _held[key]
        lock.release()


def is_locked_here(path: str | Path) -> bool:
    """Whether this process holds the lock of ``path``."""
    return str(Path(path).resolve()) in _held
