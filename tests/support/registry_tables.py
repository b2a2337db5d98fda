"""Copies of ctma's registry tables for one test, so that what a test registers does not leak into later tests.

Each helper takes the test's ``monkeypatch``: the copies replace the tables until the test ends, then the real
tables come back. Nothing here is shared between tests (each call copies afresh), so the helpers are safe under
pytest-xdist as well as in one process.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

import pytest

from ctma import registry

PLUGIN_NAMESPACES: tuple[str, ...] = ("sim", "game", "culture", "scout", "follower", "leader", "strategist")
"""The tables a game plugin registers into: its sims, game configs, cultures and roles."""


def copy_registry_tables(monkeypatch: pytest.MonkeyPatch, namespaces: Iterable[str]) -> None:
    """Replace the registry's tables ``namespaces`` by copies of themselves until the test ends.

    Args:
        monkeypatch: the test's monkeypatch, which restores the real tables after it.
        namespaces: the tables to copy ("sim", "game", ...); one not registered yet starts empty.
    """
    registry.namespaces()  # the built-ins and installed plugins (the Crossing) first: they stay in the real tables
    for namespace in namespaces:
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))


def import_plugin_file(monkeypatch: pytest.MonkeyPatch, path: Path, name: str) -> ModuleType:
    """Import the Python file ``path`` as the module ``name``, listed in ``sys.modules`` until the test ends.

    The module is listed before it runs, as an import lists it, because dataclasses look their module up there.
    Whatever it registers goes into the registry's current tables: copy them first (:func:`copy_registry_tables`).

    Args:
        monkeypatch: the test's monkeypatch, which takes the module out of ``sys.modules`` after it.
        path: the file to import.
        name: the module's name.

    Returns:
        The freshly imported module.
    """
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
    return module
