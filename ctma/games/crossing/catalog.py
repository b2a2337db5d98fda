"""What the Crossing brings to the command line, registered as any plugin registers its own.

* the paper's training presets (:mod:`ctma.games.crossing.paper.presets`): ``ctma presets``,
  ``ctma train preset:NAME``;
* the shipped teams (package data ``ctma/games/crossing/pretrained/NAME/``): ``ctma evaluate pretrained:NAME``;
* the demo pipeline (package data ``ctma/games/crossing/presets/demo.yaml``), shown beside the shipped
  ``moonshot`` and ``baseline`` teams: ``ctma demo``;
* the paper's reproduction (:mod:`ctma.games.crossing.paper.reproduce`): ``ctma reproduce``.

Imported by :mod:`ctma.games.crossing.plugin`. It imports nothing heavy: the grids and the training configs are
imported when a command uses them.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from ctma import registry
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.paper import presets

DEMO = "crossing"
"""The id of the Crossing's demo and of the paper's reproduction (``ctma demo crossing``)."""
SHOWCASE = ("moonshot", "baseline")
"""The shipped teams the demo shows after its pipeline, in order (the first one is drawn)."""


def package_folder() -> Any:
    """The Crossing's package data folder (an ``importlib.resources`` traversable)."""
    return resources.files("ctma.games.crossing")


def _team(name: str) -> Any:
    return lambda: package_folder() / "pretrained" / name


def _preset(name: str) -> Any:
    return lambda: presets.preset_dict(name)


def demo_config() -> Any:
    """The demo's pipeline config file (package data)."""
    return package_folder() / "presets" / "demo.yaml"


def reproduce(out: str | Path, experiments: Any = None, **options: Any) -> Path:
    """The paper's reproduction (:func:`ctma.games.crossing.paper.reproduce.reproduce`), imported on use."""
    from ctma.games.crossing.paper.reproduce import reproduce as run

    return run(out, experiments, **options)


def register() -> None:
    """Register the paper's presets (in the paper's order), the shipped teams, the demo and the reproduction."""
    for name in presets.PRESETS:
        registry.register_preset(name, _preset(name), description=presets.describe(name))
    shipped = package_folder() / "pretrained"
    for folder in sorted(shipped.iterdir(), key=lambda item: item.name):
        if folder.is_dir() and (folder / "team.json").is_file():
            registry.register_team(folder.name, _team(folder.name), description="a team shipped with the Crossing")
    game = CrossingConfig.vec_sim_id
    registry.register_demo(
        DEMO,
        demo_config,
        game=game,
        showcase=SHOWCASE,
        description="the whole CTMA pipeline on the Crossing at a small budget",
    )
    registry.register_reproduction(
        DEMO,
        reproduce,
        game=game,
        experiments=presets.EXPERIMENTS,
        description="the paper's grids (Tables 3-5) over seeds, beside its printed numbers",
    )


register()
