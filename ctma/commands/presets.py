"""``ctma presets [--write DIR]``: list the paper's training presets, or write them as YAML files."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "presets"
HELP = "list the paper's training presets (use them as `ctma train preset:NAME`), or write them as YAML"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--write", metavar="DIR", help="write one YAML file per preset into DIR")


def run(args: argparse.Namespace) -> int:
    import yaml

    from ctma.experiments.paper import PRESETS
    from ctma.io.files import atomic_write_text

    for name, data in PRESETS.items():
        if args.write:
            atomic_write_text(Path(args.write) / f"{name}.yaml", yaml.safe_dump(data, sort_keys=False))
        print(f"{name}: {data['steps']} steps, culture {data['culture']['id']}, zones {data['zones']}")
    return 0
