"""Shared set-up of the whole test suite."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread_per_session() -> Iterator[None]:
    """Run every test on one torch intra-op thread (the CLI's default, see ``ctma.cli.configure_threads``).

    ctma's networks are tiny: with more threads each op waits for all of them, and on a machine whose other
    cores are busy a 2-thread forward was measured 40x slower than a 1-thread one.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)
