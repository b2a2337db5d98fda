"""Progress of long loops on the console: training episodes, evaluation steps, pipeline work.

:class:`ProgressDisplay` shows one line per task. On a terminal it is a `rich` progress bar with the count,
the elapsed time and an ETA; when the output is not a terminal (a log file, CI, ``nohup``) it prints one plain
line when a task starts, one per ``interval`` seconds while it runs and one when it ends, so logs stay
readable; disabled (``--no-progress``), it prints nothing. Progress goes to standard error, so standard output
keeps a command's results and messages (:meth:`ProgressDisplay.log`).

Example:
    >>> with ProgressDisplay() as display:                          # doctest: +SKIP
    ...     display.start("train", total=300, description="train tiny", unit="episodes")
    ...     for episode in range(300):
    ...         ...
    ...         display.update("train", episode + 1, status="crossed EMA 0.42")
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

DEFAULT_INTERVAL = 30.0
"""Seconds between two plain progress lines of one task in non-interactive output."""


@dataclass
class _Task:
    description: str
    total: int
    unit: str
    start_completed: int
    completed: int
    status: str = ""
    began: float = field(default_factory=time.monotonic)
    last_line: float = field(default_factory=time.monotonic)
    bar_id: Any = None


class ProgressDisplay:
    """Progress bars with ETA (a terminal), plain lines per interval (not a terminal), or nothing (disabled).

    Args:
        enabled: False prints nothing at all.
        stream: Where to write (default: standard error at construction time).
        interval: Seconds between plain lines of one task when the stream is not a terminal.
        interactive: Force bars (True) or plain lines (False); default: bars exactly when ``stream`` is a
            terminal.
    """

    def __init__(
        self,
        enabled: bool = True,
        *,
        stream: TextIO | None = None,
        interval: float = DEFAULT_INTERVAL,
        interactive: bool | None = None,
    ) -> None:
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self._tasks: dict[str, _Task] = {}
        self._bars: Any = None
        self._console: Any = None
        if interactive is None:
            interactive = _isatty(self.stream)
        self.interactive = interactive

    # ------------------------------------------------------------------ tasks

    def start(self, key: str, total: int, description: str | None = None, *, completed: int = 0,
              unit: str = "") -> None:
        """Begin (or restart) task ``key``: ``completed`` of ``total`` units done already (a resume)."""
        if not self.enabled:
            return
        if key in self._tasks:
            self.finish(key)
        task = _Task(description or key, max(int(total), 0), unit, completed, completed)
        self._tasks[key] = task
        if self.interactive:
            bars = self._ensure_bars()
            task.bar_id = bars.add_task(task.description, total=task.total, completed=completed, status="",
                                        unit=unit)
        else:
            self._line(f"{task.description}: {self._count(task)}, started")

    def update(self, key: str, completed: int, status: str | None = None) -> None:
        """Set how much of task ``key`` is done (and its status text); a finished task ends by itself."""
        if not self.enabled or key not in self._tasks:
            return
        task = self._tasks[key]
        task.completed = int(completed)
        if status is not None:
            task.status = status
        if self.interactive:
            self._bars.update(task.bar_id, completed=task.completed, status=task.status)
        elif time.monotonic() - task.last_line >= self.interval and task.completed < task.total:
            self._line(self._plain(task), task)
        if task.total and task.completed >= task.total:
            self.finish(key)

    def advance(self, key: str, amount: int = 1, status: str | None = None) -> None:
        """Add ``amount`` done units to task ``key``."""
        if self.enabled and key in self._tasks:
            self.update(key, self._tasks[key].completed + amount, status)

    def finish(self, key: str) -> None:
        """End task ``key`` (its final line stays visible)."""
        task = self._tasks.pop(key, None) if self.enabled else None
        if task is None:
            return
        if self.interactive:
            self._bars.update(task.bar_id, completed=task.completed, status=task.status)
            self._bars.stop_task(task.bar_id)
        else:
            elapsed = _duration(time.monotonic() - task.began)
            status = f", {task.status}" if task.status else ""
            ended = "in" if task.completed >= task.total else "stopped after"
            self._line(f"{task.description}: {self._count(task)} {ended} {elapsed}{status}")

    def log(self, text: str) -> None:
        """Print a message to standard output (above the bars when both are the terminal), even when disabled."""
        print(text, file=sys.stdout, flush=True)

    def close(self) -> None:
        """End every task and stop the bars."""
        for key in list(self._tasks):
            self.finish(key)
        if self._bars is not None:
            self._bars.stop()
            self._bars = None

    def __enter__(self) -> ProgressDisplay:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ internals

    def _ensure_bars(self) -> Any:
        if self._bars is None:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bars = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[unit]}"), TimeElapsedColumn(), TextColumn("ETA"),
                TimeRemainingColumn(), TextColumn("{task.fields[status]}"),
                console=Console(file=self.stream, force_terminal=True),
                # Lines printed to stdout go above the bars when stdout is the same terminal; redirected to a
                # file, stdout is left alone (rich would otherwise send them to the bars' stream).
                redirect_stdout=_isatty(sys.stdout), redirect_stderr=False,
            )
            self._bars.start()
        return self._bars

    def _line(self, text: str, task: _Task | None = None) -> None:
        print(text, file=self.stream, flush=True)
        if task is not None:
            task.last_line = time.monotonic()

    def _count(self, task: _Task) -> str:
        unit = f" {task.unit}" if task.unit else ""
        return f"{task.completed}/{task.total}{unit}"

    def _plain(self, task: _Task) -> str:
        now = time.monotonic()
        elapsed = now - task.began
        done = task.completed - task.start_completed
        left = task.total - task.completed
        eta = _duration(elapsed / done * left) if done > 0 else "?"
        percent = 100.0 * task.completed / task.total if task.total else 100.0
        status = f", {task.status}" if task.status else ""
        return (f"{task.description}: {self._count(task)} ({percent:.0f}%), {_duration(elapsed)} elapsed, "
                f"ETA {eta}{status}")


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _duration(seconds: float) -> str:
    """``1:02:03`` / ``2:03`` style durations."""
    seconds = int(round(max(seconds, 0.0)))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"
