"""Shared set-up of the learning tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread() -> Iterator[None]:
    """Run each learning test on one intra-op thread (restored afterwards).

    The networks are tiny: with several threads every op waits for all of them, so while another process holds
    a core each op can stall for a scheduler tick. One thread keeps the tests fast and steady.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)
