"""The ``ctma`` command line: one sub-command per module in :mod:`ctma.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``, and may
define ``resume_hint(args) -> tuple[str | None, str] | None``: where an interrupted command stopped (or None)
and the command line that resumes it, printed after Ctrl-C and after a file system error. ``args.argv`` holds the
command's own arguments; :func:`command_line` formats them, for a command that resumes by running it again.

What the user can fix is reported in one line on standard error (plus, where the command can be resumed, the
line that resumes it), without a traceback:

* bad input (:class:`ctma.config.ConfigError`, ``ValueError`` and ctma's other error classes, which derive from
  it, ``KeyError``, missing files): exit status 2;
* a file system that refuses a write or a read (read-only, full, over quota or over the file size limit, no
  permission; :data:`USER_OS_ERRORS`) or fails (any other OS error, its traceback written to a log file named
  in the line): exit status 1, with the resume hint where the command has one;
* grid tasks that failed (a killed worker, a task's own error): exit status 1, naming the first, with the
  tracebacks in a log file; re-running the command resumes them;
* an exception raised in a plugin's own code (``--plugin``): exit status 1, naming the plugin's file and line;
* Ctrl-C, SIGTERM and SIGHUP: exit status 130, 143 and 129, printing where the command stopped and the resume
  hint.

Anything else is a bug in ctma and keeps its traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import shlex
import signal
import sys
import tempfile
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

USER_OS_ERRORS: dict[int, str] = {
    errno.EROFS: "the file system is read-only",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "the disk quota is exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOTDIR: "a part of the path is not a directory",
    errno.EISDIR: "it is a directory",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.EFBIG: "the file is larger than the file size limit allows (ulimit -f)",
}
"""OS errors that come from the user's machine or paths, not from ctma, by errno: their one-line explanation."""

_OUT_OF_SPACE = (errno.ENOSPC, errno.EDQUOT)
_FIX_BEFORE_RESUMING = {
    errno.ENOSPC: "free some space",
    errno.EDQUOT: "free some space",
    errno.EFBIG: "raise the file size limit (ulimit -f)",
}
_SIGNALS = {signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}
"""Signals that end a command like Ctrl-C does (the resume hint printed), with exit status 128 + the signal."""
_plugin_files: set[str] = set()
"""The source files of the plugins loaded (an exception raised in one is the plugin's, not bad input)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: unwinds the command as Ctrl-C does (every ``finally`` runs, files stay whole).

    Attributes:
        signum: The signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

COMMAND_MODULES = [
    "ctma.commands.render",
    "ctma.commands.train",
    "ctma.commands.evaluate",
    "ctma.commands.presets",
    "ctma.commands.run",
    "ctma.commands.demo",
    "ctma.commands.reproduce",
]


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    """The argument parser and the command modules by name."""
    parser = argparse.ArgumentParser(prog="ctma", description="Cross-functional team multi-agent RL.")
    parser.add_argument("--threads", type=int, help="torch intra-op threads (default: $CTMA_NUM_THREADS or 1)")
    parser.add_argument("--plugin", action="append", default=[], metavar="MODULE_OR_FILE",
                        help="import a module or .py file first (it registers its sims, cultures, roles)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules: dict[str, object] = {}
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        modules[module.NAME] = module
    return parser, modules


def configure_threads(threads: int | None) -> None:
    """Set torch's intra-op threads: ``--threads``, else ``CTMA_NUM_THREADS``, else 1.

    ctma's networks are tiny and its batches small, so extra intra-op threads mostly add synchronisation: each op
    waits for every thread, and while another process holds a core it can stall for a scheduler tick (see the
    "Threads" section of docs/performance.md).
    Parallelism comes from batching many envs and runs instead.
    """
    most = os.cpu_count() or 1
    if threads is not None:
        value, what = threads, "--threads"
    else:
        text, what = os.environ.get("CTMA_NUM_THREADS", "1"), "CTMA_NUM_THREADS"
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"{what} must be an integer 1..{most} (this machine's CPUs), got {text!r}") from None
    # Checked before torch sees it: a huge count makes torch allocate thread pools until it crashes.
    if not 1 <= value <= most:
        raise ValueError(f"{what} must be 1..{most} (this machine's CPUs), got {value}")
    import torch

    torch.set_num_threads(value)


def configure_malloc() -> None:
    """Let the process's heap keep freed memory (:func:`ctma.learn.trainer.tune_malloc`): the update's
    tensors of a few MB then reuse it instead of faulting in fresh pages every chunk (about a tenth of an
    8-run episode's CPU time, ``benchmarks/train_throughput.py``). The command line owns its process, so it
    opts in; the library never does on its own. No effect off glibc."""
    from ctma.learn.trainer import tune_malloc

    tune_malloc()


def load_plugin(name: str) -> None:
    """Import a plugin: a module name (``my_pkg.roles``) or a path to a ``.py`` file."""
    import importlib.util
    from pathlib import Path

    path = Path(name)
    if name.endswith(".py"):
        if not path.is_file():
            raise FileNotFoundError(f"plugin file {name!r} does not exist")
        _plugin_files.add(str(path.resolve()))
        spec = importlib.util.spec_from_file_location(f"ctma_plugin_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        try:
            spec.loader.exec_module(module)
        except SyntaxError as error:
            raise ValueError(f"plugin file {name!r} is not valid Python: line {error.lineno}: {error.msg}") from None
        except (ValueError, TypeError) as error:
            _refused_registration(name, error)
        return
    found = importlib.util.find_spec(name) if not name.startswith(".") else None
    if found is not None and found.origin:
        # The module's file, or every file of its package.
        origin = Path(found.origin).resolve()
        _plugin_files.add(str(origin.parent) + os.sep if origin.name == "__init__.py" else str(origin))
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as error:
        raise ValueError(f"plugin module {name!r} cannot be imported: {error}") from None
    except SyntaxError as error:
        raise ValueError(f"plugin module {name!r} is not valid Python: {error.filename}, line {error.lineno}: "
                         f"{error.msg}") from None
    except (ValueError, TypeError) as error:
        _refused_registration(name, error)


def _refused_registration(plugin: str, error: Exception) -> None:
    """Name the plugin in what ctma refused while importing it (a duplicate id, a class that is no game config).

    An error raised by the plugin's own code is re-raised unchanged: it is the plugin's, reported with its line.
    """
    if _plugin_frame(error.__traceback__) is not None:
        raise error
    raise ValueError(f"plugin {plugin!r}: {_first_line(error)}") from None


def command_line(args: argparse.Namespace) -> str:
    """The command line that ran ``args`` (``ctma ...``), quoted for a shell."""
    return shlex.join(["ctma", *getattr(args, "argv", [])])


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ctma`` console script."""
    from ctma.config import ConfigError

    parser, modules = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    if args.command is None:
        parser.print_help()
        return 2
    module = modules[args.command]
    with _signals_as_interrupts():
        try:
            configure_threads(args.threads)
            configure_malloc()
            if args.plugin:  # the built-ins register first, so a plugin's taken id is refused naming the plugin
                from ctma import registry

                registry.namespaces()
            for plugin in args.plugin:
                load_plugin(plugin)
            return int(module.run(args) or 0)  # type: ignore[attr-defined]
        except KeyboardInterrupt as error:
            signum = error.signum if isinstance(error, Terminated) else None
            stopped = f"terminated by {_SIGNALS[signum]}" if signum is not None else "interrupted"
            where, resume = _resume_hint(module, args)
            print(f"\nctma {args.command}: {stopped}" + (f": {where}" if where else ""), file=sys.stderr)
            if resume:
                print(f"  resume with: {resume}", file=sys.stderr)
            return 128 + signum if signum is not None else 130
        except Exception as error:  # noqa: BLE001 - reported as one line where it is the user's to act on
            return _report(error, module, args, ConfigError)


def _report(error: Exception, module: Any, args: argparse.Namespace, config_error: type) -> int:
    """Print ``error`` in one line (and the resume hint) and return the exit status; re-raise a ctma bug."""
    from ctma.experiments.backends import GridError

    plugin = _plugin_frame(error.__traceback__)
    if plugin is not None:
        log = _write_traceback(error, args)
        where = f"{plugin.f_code.co_filename}, line {plugin.f_lineno}, in {plugin.f_code.co_name}"
        print(f"ctma {args.command}: error in a plugin: {type(error).__name__}: {_first_line(error)} ({where}; "
              f"the traceback: {log})", file=sys.stderr)
        return 1
    if isinstance(error, GridError):
        log = _write_traceback(error, args, extra=error.failures.values())
        name, first = next(iter(error.failures.items()))
        print(f"ctma {args.command}: error: {len(error.failures)} of {len(error.results)} tasks failed (first: "
              f"{name}: {type(first).__name__}: {_first_line(first)}); the others finished, and running the same "
              f"command again resumes the failed ones (tracebacks: {log})", file=sys.stderr)
        return 1
    if isinstance(error, (config_error, ValueError, KeyError, FileNotFoundError, FileExistsError)):
        message = str(error.args[0] if isinstance(error, KeyError) and error.args else error)
        print(f"ctma {args.command}: error: {_one_line(message)}", file=sys.stderr)
        return 2
    if isinstance(error, OSError):
        return _report_os_error(error, module, args)
    raise error


def _report_os_error(error: OSError, module: Any, args: argparse.Namespace) -> int:
    """One line for a file system error (the user's to fix, or the machine's: its traceback in a log)."""
    where = f" {error.filename!r}" if error.filename else ""
    if error.errno in USER_OS_ERRORS:
        verb = "cannot write" if error.errno in (errno.EROFS, errno.EFBIG, *_OUT_OF_SPACE) else "cannot use"
        print(f"ctma {args.command}: error: {verb}{where}: {USER_OS_ERRORS[error.errno]} [Errno {error.errno}]",
              file=sys.stderr)
    else:
        log = _write_traceback(error, args)
        print(f"ctma {args.command}: error: the operating system failed on{where or ' a file'}: "
              f"{error.strerror or error} [Errno {error.errno}] (the traceback: {log})", file=sys.stderr)
    stopped, resume = _resume_hint(module, args)
    if resume:
        fix = _FIX_BEFORE_RESUMING.get(error.errno or 0, "fix that")
        print(f"  {stopped + '; ' if stopped else ''}{fix}, then resume with: {resume}", file=sys.stderr)
    return 1


@contextmanager
def _signals_as_interrupts() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` while the command runs (the handlers before are restored)."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise Terminated(signum)

    before: dict[int, Any] = {}
    try:
        for signum in _SIGNALS:
            before[signum] = signal.signal(signum, handler)
    except ValueError:  # not the main thread (ctma called from a thread): signals stay as they are
        pass
    try:
        yield
    finally:
        for signum, previous in before.items():
            signal.signal(signum, previous)


def _plugin_frame(tb: TracebackType | None) -> FrameType | None:
    """The plugin's frame that raised, if the innermost frame of ctma's or a plugin's code is a plugin's."""
    import ctma

    package = str(Path(ctma.__file__).resolve().parent) + os.sep
    last: FrameType | None = None
    owner = ""
    while tb is not None:
        file = str(Path(tb.tb_frame.f_code.co_filename).resolve()) if tb.tb_frame.f_code.co_filename else ""
        if _is_plugin_file(file):
            last, owner = tb.tb_frame, "plugin"
        elif file.startswith(package):
            last, owner = tb.tb_frame, "ctma"
        tb = tb.tb_next
    return last if owner == "plugin" else None


def _is_plugin_file(file: str) -> bool:
    return any(file == known or (known.endswith(os.sep) and file.startswith(known)) for known in _plugin_files)


def _one_line(message: str) -> str:
    """A message of several lines (a config error lists one problem a line) as one: ``head: a; b``."""
    head, *rest = message.strip().splitlines() or [""]
    if not rest:
        return head
    return f"{head.rstrip(':')}: " + "; ".join(line.strip() for line in rest if line.strip())


def _first_line(error: BaseException) -> str:
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def _write_traceback(error: BaseException, args: argparse.Namespace, extra: Any = ()) -> str:
    """Write the full traceback (and those of ``extra`` exceptions) to ``ctma-error.log`` in the command's run
    directory, else to ``ctma-error-PID.log`` in the temporary directory; return where (or why it could not be
    written)."""
    text = "".join(traceback.format_exception(error))
    for other in extra:
        text += "\n" + "".join(traceback.format_exception(other))
    run_dir = getattr(args, "run_dir", None) or getattr(args, "out", None)
    # Only into a run directory that exists as one (its marker written): a log must not make a directory that
    # a command was about to start a run in look taken.
    markers = ("run.json", "pipeline.json")
    if run_dir is not None and any((Path(run_dir) / marker).is_file() for marker in markers):
        path = Path(run_dir) / "ctma-error.log"
    else:
        path = Path(tempfile.gettempdir()) / f"ctma-error-{os.getpid()}.log"
    try:
        path.write_text(text)
    except OSError as failure:
        return f"not written: {failure.strerror}"
    return str(path)


def _resume_hint(module: Any, args: argparse.Namespace) -> tuple[str | None, str | None]:
    """The command's ``resume_hint(args)``: (where it stopped, the command that resumes), either may be None."""
    hook = getattr(module, "resume_hint", None)
    hint = hook(args) if hook is not None else None
    return hint if hint is not None else (None, None)


if __name__ == "__main__":
    sys.exit(main())
