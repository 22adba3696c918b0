"""Render fixtures: skip (with the probe's reason) where offscreen rendering is unavailable."""

from __future__ import annotations

import pytest

from pointshape import render


@pytest.fixture
def renderer():
    """The shared render worker's verdict; skips the test, with the reason, if rendering fails."""
    ok, reason = render.probe()
    if not ok:
        pytest.skip(f"offscreen rendering unavailable: {reason}")
    return reason


@pytest.fixture
def broken_renderer(monkeypatch):
    """Make the next render worker fail as told (``request.param``-free: tests set the mode)."""

    def _break(mode: str, var: str = "POINTSHAPE_RENDER_FAIL", value: str | None = None) -> None:
        render.reset()
        monkeypatch.setenv(var, value if value is not None else mode)

    yield _break
    monkeypatch.undo()
    render.reset()  # the next test probes afresh, without the failure
