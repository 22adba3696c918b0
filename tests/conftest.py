"""Shared test fixtures: paths to the shipped datasets (tests never need ../shared), the
render probe."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ROOT / "datasets"
PIPELINES = ROOT / "pipelines"
CONFIGS = ROOT / "configs"


@pytest.fixture
def datasets() -> Path:
    return DATASETS


@pytest.fixture
def pipelines_dir() -> Path:
    return PIPELINES


@pytest.fixture
def configs_dir() -> Path:
    return CONFIGS


@pytest.fixture(scope="module")
def renderer() -> str:
    """The render probe's verdict; skips the test, with the reason, where offscreen
    rendering fails here."""
    from pointshape import render

    ok, reason = render.probe()
    if not ok:
        pytest.skip(f"offscreen rendering unavailable: {reason}")
    return reason
