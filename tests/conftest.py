"""Shared set-up of the whole test suite."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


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
