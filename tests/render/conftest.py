"""Render fixtures: a worker made to fail on purpose (`renderer` is in tests/conftest.py)."""

from __future__ import annotations

import pytest

from pointshape import render


@pytest.fixture
def broken_renderer(monkeypatch):
    """Make the next render worker fail as told (``request.param``-free: tests set the mode)."""

    def _break(mode: str, var: str = "POINTSHAPE_RENDER_FAIL", value: str | None = None) -> None:
        render.reset()
        monkeypatch.setenv(var, value if value is not None else mode)

    yield _break
    monkeypatch.undo()
    render.reset()  # the next test probes afresh, without the failure
