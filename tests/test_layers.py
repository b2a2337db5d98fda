"""Layers point one way: no module of ctma imports a module of a layer above its own (docs/architecture.md,
"Layers"). Every import counts, the ones inside functions and under TYPE_CHECKING too."""

from __future__ import annotations

import ast
from pathlib import Path

import ctma

PACKAGE = Path(ctma.__file__).resolve().parent

LAYERS: tuple[tuple[str, ...], ...] = (
    ("config", "seeding", "registry", "io", "progress"),  # foundation: configs, seeds, the registry, files
    ("sims",),  # games: the sim protocol, grids, paths, zone schedules, the Crossing
    ("cultures",),  # reward shaping over a step's events
    ("eval",),  # the one episode loop, metrics, the evaluation protocol, leader rollouts
    ("learn",),  # networks, REINFORCE, the batched trainer, the CEM optimiser
    ("training",),  # a training config trained into a run directory
    ("roles",),  # scouts, followers, leaders, strategists
    ("pipeline", "report", "experiments", "teams"),  # the CTMA steps; the paper's grids; teams to evaluate
    ("commands", "cli", "plugins", "testing", "__init__"),  # the command line, the built-ins, plugin tools
)
"""ctma's sub-packages and top-level modules, bottom layer first."""

KNOWN: dict[str, str] = {}
"""Imports that still point up, each with the reason it must move (remove an entry once it is fixed)."""


def layer_of(module: str) -> int:
    """The layer index of a ctma module (``ctma.x.y`` by its first part ``x``)."""
    part = module.split(".")[1] if "." in module else "__init__"
    for index, names in enumerate(LAYERS):
        if part in names:
            return index
    raise AssertionError(f"{module} belongs to no layer: add {part!r} to LAYERS (and to docs/architecture.md)")


def module_name(path: Path) -> str:
    parts = ("ctma", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """The ctma modules a file imports (``from ctma import registry`` counts as ``ctma.registry``)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "ctma"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "ctma":
            if node.module == "ctma":
                found |= {f"ctma.{a.name}" for a in node.names}
            else:
                found.add(node.module)
    return found


def upward_imports() -> set[str]:
    upward = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        importer = module_name(path)
        for imported in imported_modules(path):
            if imported != "ctma.__version__" and layer_of(imported) > layer_of(importer):
                upward.add(f"{importer} -> {imported}")
    return upward


def test_no_module_imports_a_layer_above_its_own() -> None:
    upward = upward_imports()
    new = sorted(upward - set(KNOWN))
    assert not new, "imports that point up a layer:\n  " + "\n  ".join(new)
    fixed = sorted(set(KNOWN) - upward)
    assert not fixed, f"fixed, remove from KNOWN: {fixed}"


def test_the_layer_check_sees_an_upward_import(tmp_path: Path) -> None:
    source = tmp_path / "mod.py"
    source.write_text("def f():\n    from ctma.roles.base import Leader\n    from ctma import registry\n")
    assert imported_modules(source) == {"ctma.roles.base", "ctma.registry"}
    assert layer_of("ctma.sims.paths") < layer_of("ctma.eval.episodes") < layer_of("ctma.roles.base")
    assert layer_of("ctma.registry") == 0 and layer_of("ctma") == len(LAYERS) - 1
