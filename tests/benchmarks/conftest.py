"""Shared benchmark helpers (``--import-mode=importlib``: helpers come as fixtures)."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest


def best_of(fn: Callable[[], object], repeats: int = 1, rounds: int = 5) -> float:
    """Best mean seconds per call of ``fn`` over ``rounds`` rounds of ``repeats`` calls."""
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


@pytest.fixture(scope="session")
def timer() -> Callable[..., float]:
    """:func:`best_of`, for benchmarks that time a peer by hand beside pytest-benchmark."""
    return best_of
