"""The ``ctma`` command line: one sub-command per module in :mod:`ctma.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``, and may
define ``resume_hint(args) -> tuple[str | None, str] | None``: where an interrupted command stopped (or None)
and the command line that resumes it, printed after Ctrl-C and after a full disk. ``args.argv`` holds the
command's own arguments; :func:`command_line` formats them, for a command that resumes by running it again.

What the user can fix is reported in one line on standard error, without a traceback:

* bad input (:class:`ctma.config.ConfigError`, ``ValueError`` and ctma's other error classes, which derive from
  it, ``KeyError``, missing files): exit status 2;
* a file system that refuses a write (read-only, full, over quota, no permission; :data:`USER_OS_ERRORS`):
  exit status 1, with the resume hint where the command has one;
* Ctrl-C: exit status 130, printing the resume hint.

Anything else is a bug in ctma and keeps its traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import shlex
import sys
from collections.abc import Sequence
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
}
"""OS errors that come from the user's machine or paths, not from ctma, by errno: their one-line explanation."""

_OUT_OF_SPACE = (errno.ENOSPC, errno.EDQUOT)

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
    import os

    value = threads if threads is not None else int(os.environ.get("CTMA_NUM_THREADS", "1"))
    if value < 1:
        raise ValueError(f"--threads must be >= 1, got {value}")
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
        spec = importlib.util.spec_from_file_location(f"ctma_plugin_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        return
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as error:
        raise ValueError(f"plugin module {name!r} cannot be imported: {error}") from None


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
    try:
        configure_threads(args.threads)
        configure_malloc()
        for plugin in args.plugin:
            load_plugin(plugin)
        return int(module.run(args) or 0)  # type: ignore[attr-defined]
    except KeyboardInterrupt:
        where, resume = _resume_hint(module, args)
        print(f"\nctma {args.command}: interrupted" + (f": {where}" if where else ""), file=sys.stderr)
        if resume:
            print(f"  resume with: {resume}", file=sys.stderr)
        return 130
    except (ConfigError, ValueError, KeyError, FileNotFoundError, FileExistsError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"ctma {args.command}: error: {message}", file=sys.stderr)
        return 2
    except OSError as error:
        if error.errno not in USER_OS_ERRORS:
            raise
        verb = "cannot write" if error.errno in (errno.EROFS, *_OUT_OF_SPACE) else "cannot use"
        where = f" {error.filename!r}" if error.filename else ""
        print(f"ctma {args.command}: error: {verb}{where}: {USER_OS_ERRORS[error.errno]} [Errno {error.errno}]",
              file=sys.stderr)
        where, resume = _resume_hint(module, args) if error.errno in _OUT_OF_SPACE else (None, None)
        if resume:
            print(f"  {where + '; ' if where else ''}free some space, then resume with: {resume}", file=sys.stderr)
        return 1


def _resume_hint(module: Any, args: argparse.Namespace) -> tuple[str | None, str | None]:
    """The command's ``resume_hint(args)``: (where it stopped, the command that resumes), either may be None."""
    hook = getattr(module, "resume_hint", None)
    hint = hook(args) if hook is not None else None
    return hint if hint is not None else (None, None)


if __name__ == "__main__":
    sys.exit(main())
