"""The wings and floors of ctma (docs/architecture.md, "Wings and layers"), checked file by file.

* The **core** (every module of ``ctma`` outside ``ctma.games``) is built in floors: no core module imports a
  module of a floor above its own, and the core imports no game.
* A **game** (``ctma.games.<name>``) may import any core module, never another game.
* No import cycle, anywhere.

Every import counts, the ones inside functions and under TYPE_CHECKING too. The deprecated import paths of a
moved module (``ctma.sims.crossing``) are aliases of their new home and checked to be nothing else.
"""

from __future__ import annotations

import ast
from pathlib import Path

import ctma

PACKAGE = Path(ctma.__file__).resolve().parent

LAYERS: tuple[tuple[str, ...], ...] = (
    ("config", "seeding", "registry", "io", "progress", "version"),  # foundation: configs, seeds, the registry, files
    ("sims",),  # the sim protocol, grids, paths, zone schedules (no game: the games are the ctma.games wing)
    ("cultures",),  # reward shaping over a step's events
    ("eval",),  # the one episode loop, metrics, the evaluation protocol, leader rollouts
    ("learn",),  # networks, REINFORCE, the batched trainer, the CEM optimiser
    ("training", "experiments"),  # a training config trained into a run directory; grids of runs on processes or Ray
    ("roles",),  # scouts, followers, leaders, strategists
    ("pipeline", "report", "teams"),  # the CTMA steps; teams to evaluate (shipped ones are registered by games)
    ("commands", "cli", "plugins", "testing", "__init__"),  # the command line, the built-ins, plugin tools
)
"""ctma's sub-packages and top-level modules, bottom layer first."""

KNOWN: dict[str, str] = {}
"""Imports that still point up, each with the reason it must move (remove an entry once it is fixed)."""

GAMES = "ctma.games"
DEPRECATED_ALIASES: dict[str, str] = {
    "ctma.sims.crossing": "ctma.games.crossing",
    "ctma.eval.ceiling": "ctma.games.crossing.ceiling",
    "ctma.eval.harvest": "ctma.games.crossing.harvest",
    "ctma.roles.planners": "ctma.games.crossing.planners",
    "ctma.experiments.ceiling_report": "ctma.games.crossing.ceiling_report",
    "ctma.experiments.paper": "ctma.games.crossing.paper.presets",
    "ctma.experiments.paper_numbers": "ctma.games.crossing.paper.numbers",
    "ctma.experiments.placement": "ctma.games.crossing.paper.placement",
    "ctma.experiments.reproduce": "ctma.games.crossing.paper.reproduce",
    "ctma.experiments.results": "ctma.games.crossing.paper.results",
    "ctma.experiments.tables": "ctma.games.crossing.paper.tables",
    "ctma.roles.scouts": "ctma.games.crossing.scouts",
    "ctma.roles.strategist.features": "ctma.games.crossing.strategist.features",
    "ctma.roles.strategist.payoffs": "ctma.games.crossing.strategist.payoffs",
    "ctma.roles.strategist.rehearsal": "ctma.games.crossing.strategist.rehearsal",
    "ctma.roles.strategist.training": "ctma.games.crossing.strategist.training",
}
"""Old import paths of moved modules (a package's submodules included): they only alias their new home."""


def alias_home(module: str) -> str | None:
    """The new home of a deprecated module path, or ``None`` for a module that is not an alias."""
    for old, new in DEPRECATED_ALIASES.items():
        if module == old or module.startswith(old + "."):
            return new + module.removeprefix(old)
    return None


GEOMETRY = ("ctma.sims.protocol", "ctma.sims.grid", "ctma.sims.paths", "ctma.sims.zones")
"""The generic geometry and the sim protocol: they never import a game (no entry of KNOWN_GAME_IMPORTS)."""

_MOVE = "the Crossing's own: moves into ctma.games.crossing"
_INVERT = "reaches the Crossing directly: must go through the sim protocol and the registry"
KNOWN_GAME_IMPORTS: dict[str, str] = {}
"""Core modules that still import the Crossing, each with the reason it must change (remove an entry once fixed)."""

DEPRECATED_NAMES: dict[str, str] = {
    "ctma.cultures": "the Crossing's culture classes, moved to ctma.games.crossing.cultures",
    "ctma.cultures.builtin": "the Crossing's culture classes, moved to ctma.games.crossing.cultures",
    "ctma.eval.metrics": "PAPER_CROSSED_REGION, the Crossing's region, now ctma.games.crossing.config's",
    "ctma.eval.protocol": "CROSSED_INFO, the Crossing's metric record, from ctma.games.crossing.config's names",
    "ctma.roles": "the Crossing's scouts, moved to ctma.games.crossing.scouts",
    "ctma.testing.cultures": "the Crossing's random events (its cultures' tests), moved to ctma.games.crossing.testing",
    "ctma.roles.strategist": "the Crossing's strategists and payoffs, moved to ctma.games.crossing.strategist",
    "ctma.roles.strategist.candidates": "the Crossing's FoodSeekingActor, in ctma.games.crossing.scripted",
    "ctma.roles.strategist.strategists": "the master-policy strategist, moved to ctma.games.crossing.strategist",
}
"""Core modules that still give the names of a module moved to a game, from a module ``__getattr__`` only."""

KNOWN_CYCLES: dict[frozenset[str], str] = {}
"""Import cycles that remain, each with its reason (remove an entry once it is broken)."""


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
    return imported_modules_of(ast.parse(path.read_text(encoding="utf-8")))


def imported_modules_of(tree: ast.AST) -> set[str]:
    """The ctma modules a parsed file (or part of one) imports."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "ctma"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "ctma":
            if node.module == "ctma":
                found |= {f"ctma.{a.name}" for a in node.names}
            else:
                found.add(node.module)
    return found


def is_core(module: str) -> bool:
    return not (module.startswith(GAMES) or alias_home(module) is not None)


def upward_imports() -> set[str]:
    upward = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        importer = module_name(path)
        if not is_core(importer):
            continue
        for imported in imported_modules(path):
            if not is_core(imported):
                continue
            if layer_of(imported) > layer_of(importer):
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


def game_of(module: str) -> str | None:
    """``ctma.games.crossing`` for any module of that game, ``None`` for a core module."""
    parts = module.split(".")
    return ".".join(parts[:3]) if module.startswith(GAMES + ".") and len(parts) >= 3 else None


def import_graph() -> dict[str, set[str]]:
    """Each module of ctma and the ctma modules it imports (``from pkg import sub`` counts as ``pkg.sub``)."""
    modules = {module_name(path): path for path in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    targets.add(sub if sub in modules else node.module)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> set[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: set[frozenset[str]] = set()
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.add(frozenset(component))
    return found


def getattr_only_imports(path: Path) -> set[str]:
    """The ctma modules a file imports only inside a module-level ``__getattr__`` (a deprecated name's alias)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    inside: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "__getattr__":
            inside |= imported_modules_of(ast.Module(body=[node], type_ignores=[]))
    outside = imported_modules_of(
        ast.Module(
            body=[n for n in tree.body if not (isinstance(n, ast.FunctionDef) and n.name == "__getattr__")],
            type_ignores=[],
        )
    )
    return inside - outside


def game_importers(graph: dict[str, set[str]]) -> set[str]:
    """The core modules of ``graph`` that import a game's module (or a deprecated alias of one)."""
    return {m for m, targets in graph.items() if is_core(m) and any(not is_core(t) for t in targets)}


def test_the_core_imports_no_game() -> None:
    graph = import_graph()
    for module, reason in DEPRECATED_NAMES.items():
        path = PACKAGE.joinpath(*module.split(".")[1:])
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        aliased = {t for t in graph[module] if not is_core(t)}
        assert aliased, f"{module} gives no moved names any more: remove it from DEPRECATED_NAMES"
        allowed = getattr_only_imports(path)
        outside = {t for t in aliased if not any(t == a or t.startswith(a + ".") for a in allowed)}
        assert not outside, f"{module} imports {sorted(outside)} outside its __getattr__ ({reason})"
        graph[module] = {t for t in graph[module] if is_core(t)}
    importing = game_importers(graph)
    new = sorted(importing - set(KNOWN_GAME_IMPORTS))
    assert not new, "core modules that import a game (go through ctma.sims.protocol and the registry):\n  " + (
        "\n  ".join(new)
    )
    fixed = sorted(set(KNOWN_GAME_IMPORTS) - importing)
    assert not fixed, f"no longer import a game, remove from KNOWN_GAME_IMPORTS: {fixed}"


def test_the_generic_geometry_imports_no_game() -> None:
    graph = import_graph()
    assert not set(GEOMETRY) & set(KNOWN_GAME_IMPORTS)
    for module in GEOMETRY:
        assert all(is_core(t) for t in graph[module]), f"{module} imports a game: {sorted(graph[module])}"


def test_a_game_imports_no_other_game() -> None:
    for module, targets in import_graph().items():
        game = game_of(module)
        if game is None:
            continue
        others = sorted(t for t in targets if game_of(t) not in (None, game))
        assert not others, f"{module} (of {game}) imports another game: {others}"


def test_the_deprecated_paths_only_alias_their_new_home() -> None:
    for module, targets in import_graph().items():
        home = alias_home(module)
        if home is not None:
            assert targets <= {home}, f"{module} must only alias {home}, imports {sorted(targets)}"


def test_no_import_cycle() -> None:
    found = cycles(import_graph())
    new = [sorted(c) for c in found - set(KNOWN_CYCLES)]
    assert not new, f"import cycles: {new}"
    fixed = [sorted(c) for c in set(KNOWN_CYCLES) - found]
    assert not fixed, f"broken cycles, remove from KNOWN_CYCLES: {fixed}"


def test_the_cycle_check_finds_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == {frozenset({"a", "b", "c"})}
    assert game_of("ctma.games.crossing.engine") == "ctma.games.crossing" and game_of("ctma.eval.metrics") is None


PAPER = "ctma.games.crossing.paper"
"""The paper's presets, printed numbers and grids: the Crossing's, no floor of the core."""


def test_the_papers_experiments_and_shipped_teams_are_the_crossings() -> None:
    """``ctma.experiments`` keeps only the game-free grid backends; the paper's modules live in the Crossing's wing
    (their old paths alias it), the shipped teams are its package data, and a core module importing either the
    new home or an old path is caught."""
    graph = import_graph()
    moved = {old: new for old, new in DEPRECATED_ALIASES.items() if old.startswith("ctma.experiments.")}
    assert all(new.startswith("ctma.games.crossing.") for new in moved.values())
    assert {m for m in graph if m.startswith("ctma.experiments")} - set(moved) == {
        "ctma.experiments",
        "ctma.experiments.backends",
    }
    assert all(is_core(t) for t in graph["ctma.experiments.backends"])
    assert {m for m in graph if m.startswith(PAPER + ".")} >= set(moved.values()) - {
        "ctma.games.crossing.ceiling_report"
    }
    assert not (PACKAGE / "pretrained").exists() and (PACKAGE / "games" / "crossing" / "pretrained").is_dir()
    # The check sees a core module that reaches the paper, by its new home or by an old path.
    for target in (f"{PAPER}.presets", "ctma.experiments.paper", "ctma.experiments.paper_numbers"):
        assert game_importers({"ctma.commands.presets": {target, "ctma.registry"}}) == {"ctma.commands.presets"}
    assert not game_importers({"ctma.commands.presets": {"ctma.registry", "ctma.experiments.backends"}})
