"""Shared set-up of the moonshot's tests (collected by the default pytest run: pyproject's testpaths)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread_per_session() -> Iterator[None]:
    """One torch intra-op thread, as tests/conftest.py sets for the library's tests (ctma's networks are tiny: with
    more threads each op waits for all of them)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)
