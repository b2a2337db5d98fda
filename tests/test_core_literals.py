"""The core (``ctma/`` outside ``ctma/games/``) holds no literal of the Crossing: not its sim ids, not its crossed
region. The default game, its metric and its region come from the plugin that declares them
(``ctma.sims.protocol.set_default_game``, the game's ``success_metric``).

Sources are parsed (``ast``), so comments and docstrings (documentation, which may name the Crossing as an
example) do not count; every other string, f-string part and tuple or list of numbers does.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import ctma
from ctma import registry
from ctma.games.crossing.config import PAPER_CROSSED_REGION

PACKAGE = Path(ctma.__file__).resolve().parent
GAMES = PACKAGE / "games"


def crossing_sim_ids() -> set[str]:
    """The sim ids the Crossing's plugin registers (read from the registry: this test names none either)."""
    registry.namespaces()
    return {
        sim_id
        for sim_id in registry.ids("sim")
        if getattr(registry.spec("sim", sim_id).entry_point, "__module__", "").startswith("ctma.games.crossing")
    }


def docstring_nodes(tree: ast.AST) -> set[int]:
    """The ids of the docstring nodes of a module, its classes and functions (and attribute docstrings: a string
    statement right after an assignment)."""
    found: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if not isinstance(body, list):
            continue
        for index, statement in enumerate(body):
            is_string = (
                isinstance(statement, ast.Expr)
                and isinstance(statement.value, ast.Constant)
                and isinstance(statement.value.value, str)
            )
            after_assignment = index > 0 and isinstance(body[index - 1], (ast.Assign, ast.AnnAssign))
            if is_string and (index == 0 or after_assignment):
                found.add(id(statement.value))
    return found


def literals(source: str) -> Iterator[tuple[int, object]]:
    """(line, value) of every string constant and every literal tuple or list of a source, docstrings left out."""
    tree = ast.parse(source)
    skip = docstring_nodes(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            yield node.lineno, node.value
        elif isinstance(node, (ast.Tuple, ast.List)):
            try:
                yield node.lineno, ast.literal_eval(node)
            except ValueError:  # names or calls inside: not a literal
                continue


def as_tuples(value: object) -> object:
    return tuple(as_tuples(v) for v in value) if isinstance(value, (list, tuple)) else value


def crossing_literals(source: str, sim_ids: set[str], region: object) -> list[str]:
    """The Crossing's literals in a source: a string holding one of its sim ids, a tuple equal to its region."""
    pattern = re.compile(r"(?<![\w-])(" + "|".join(re.escape(s) for s in sorted(sim_ids)) + r")(?![\w-])")
    found = []
    for line, value in literals(source):
        if isinstance(value, str) and pattern.search(value):
            found.append(f"line {line}: {value!r}")
        elif isinstance(value, (list, tuple)) and as_tuples(value) == region:
            found.append(f"line {line}: {value!r}")
    return found


def core_files() -> list[Path]:
    return sorted(path for path in PACKAGE.rglob("*.py") if GAMES not in path.parents)


def test_the_crossing_registers_the_ids_this_test_looks_for() -> None:
    assert {"crossing-v0", "crossing-aec-v0", "crossing-vec-v0"} <= crossing_sim_ids()


def test_no_core_module_holds_the_crossings_id_or_region() -> None:
    sim_ids, region = crossing_sim_ids(), as_tuples(PAPER_CROSSED_REGION)
    offending = {
        str(path.relative_to(PACKAGE.parent)): found
        for path in core_files()
        if (found := crossing_literals(path.read_text(encoding="utf-8"), sim_ids, region))
    }
    assert not offending, (
        "core modules holding a literal of the Crossing (take it from the plugin that declares the game, "
        f"through ctma.sims.protocol and the registry): {offending}"
    )


def test_the_check_finds_a_literal_and_leaves_docstrings_and_comments_alone() -> None:
    sim_ids, region = {"crossing-vec-v0"}, ((31, 0), (29, 20))
    source = (
        '"""A module naming "crossing-vec-v0" in its docstring."""\n'
        "# a comment naming crossing-vec-v0\n"
        "DEFAULT = 'crossing-vec-v0'\n"
        "REGION = [[31, 0], [29, 20]]\n"
        "message = f'play crossing-vec-v0 on {x}'\n"
        "OTHER = 'crossing-vec-v01'\n"
        "def f():\n"
        '    """Mentions ((31, 0), (29, 20)) and crossing-vec-v0."""\n'
        "    return ((31, 0), (29, 20))\n"
    )
    assert crossing_literals(source, sim_ids, region) == [
        "line 3: 'crossing-vec-v0'",
        "line 4: [[31, 0], [29, 20]]",
        "line 5: 'play crossing-vec-v0 on '",
        "line 9: ((31, 0), (29, 20))",
    ]
