"""The ``ctma`` command line: one sub-command per module in :mod:`ctma.commands`.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``. Errors that
come from bad input (:class:`ctma.config.ConfigError`, ``ValueError``, ``FileNotFoundError``) are printed as one
clear line and exit with status 2 instead of a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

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

    ctma's networks are tiny and its batches small, so extra intra-op threads mostly add synchronisation; on a
    busy machine a 2-thread forward was measured 40x slower than a 1-thread one (see docs/performance.md).
    Parallelism comes from batching many envs and runs instead.
    """
    import os

    value = threads if threads is not None else int(os.environ.get("CTMA_NUM_THREADS", "1"))
    if value < 1:
        raise ValueError(f"--threads must be >= 1, got {value}")
    import torch

    torch.set_num_threads(value)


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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ctma`` console script."""
    from ctma.config import ConfigError

    parser, modules = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        configure_threads(args.threads)
        for plugin in args.plugin:
            load_plugin(plugin)
        return int(modules[args.command].run(args) or 0)  # type: ignore[attr-defined]
    except (ConfigError, ValueError, KeyError, FileNotFoundError, FileExistsError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"ctma {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
