"""Shared set-up of the whole test suite."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest
import torch
from support.registry_tables import PLUGIN_NAMESPACES, copy_registry_tables, import_plugin_file

SECOND_GAME = Path(__file__).resolve().parents[1] / "examples" / "second_game.py"


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread_per_session() -> Iterator[None]:
    """Run every test on one torch intra-op thread (the CLI's default, see ``ctma.cli.configure_threads``).

    ctma's networks are tiny: with more threads each op waits for all of them, and while another process holds
    a core each op can stall for a scheduler tick.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@pytest.fixture
def gathering(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """examples/second_game.py (the Gathering game), imported into copies of the registry's tables: the sim, game,
    culture and roles it registers vanish after the test."""
    copy_registry_tables(monkeypatch, PLUGIN_NAMESPACES)
    return import_plugin_file(monkeypatch, SECOND_GAME, "second_game")
