"""Atomic file writes: write a temporary file beside the target, flush it to disk, then rename it over.

A process killed mid-write (SIGKILL, power loss) can leave its temporary file behind; :func:`remove_orphans`
deletes such leftovers when a run directory is resumed (under the directory's lock, so no live writer's file
is touched).
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

TMP_SUFFIX = ".tmp"
# ``.{target name}.{8 random characters of mkstemp}.tmp``: only files this module makes match.
_ORPHAN_RE = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")
_umask: int | None = None


def file_mode() -> int:
    """The mode a new file gets under the process's umask (``0o666 & ~umask``, e.g. 0644)."""
    global _umask
    if _umask is None:
        # os.umask can only be read by setting it; read it once, and restore it at once.
        _umask = os.umask(0o022)
        os.umask(_umask)
    return 0o666 & ~_umask


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one, never a part.

    The file gets the mode an ordinary ``open(path, "w")`` would give it (the user's umask), not the 0600 of
    the temporary file. On any error (a full disk, an interrupt) the temporary file is removed and the old
    file, if any, is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), file_mode())
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        if error.filename is None:
            # A failed write() names no file; name the one being written, so the error says where.
            raise OSError(error.errno, error.strerror, str(path)) from error
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def naming_the_file(path: str | Path) -> Iterator[None]:
    """Give an ``OSError`` raised in the block that names no file (a full disk met by an image or video writer)
    the name of ``path``, the file being written, so that the error says where."""
    try:
        yield
    except OSError as error:
        if error.filename is not None or error.errno is None:
            raise
        raise OSError(error.errno, error.strerror, str(path)) from error


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def is_orphan(path: Path) -> bool:
    """Whether ``path`` is a temporary file of :func:`atomic_write_bytes` (left behind if its writer died)."""
    return _ORPHAN_RE.match(path.name) is not None and path.is_file()


def remove_orphans(directory: str | Path, skip: Iterable[str] = ()) -> list[Path]:
    """Delete the temporary files killed writers left under ``directory``; return what was deleted.

    Args:
        directory: The tree to clean (the caller must hold its lock, so that no live writer is in it).
        skip: Names of marker files: a sub-directory holding one is another run directory, cleaned by its
            own owner under its own lock, so it is not descended into.
    """
    directory = Path(directory)
    markers = tuple(skip)
    removed: list[Path] = []
    if not directory.is_dir():
        return removed
    for item in sorted(directory.iterdir()):
        if item.is_dir() and not item.is_symlink():
            if any((item / marker).is_file() for marker in markers):
                continue
            removed += remove_orphans(item, markers)
        elif is_orphan(item):
            item.unlink(missing_ok=True)
            removed.append(item)
    return removed
