"""``ctma presets [--write DIR]``: list the registered training presets, or write them as YAML files.

The presets are the ones games and plugins register (:func:`ctma.registry.register_preset`): the Crossing's
are the paper's (:mod:`ctma.games.crossing.paper.presets`), in the paper's order.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "presets"
HELP = "list the training presets games and plugins register (the paper's; train one with `ctma train preset:NAME`)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--write", metavar="DIR", help="write one YAML file per preset into DIR")


def run(args: argparse.Namespace) -> int:
    import yaml

    from ctma import registry
    from ctma.io.files import atomic_write_text

    for spec in registry.entries(registry.PRESET):
        if args.write:
            data = dict(spec.make())
            atomic_write_text(Path(args.write) / f"{spec.id}.yaml", yaml.safe_dump(data, sort_keys=False))
        print(f"{spec.id}: {spec.description}" if spec.description else spec.id)
    return 0
