"""Shared test fixtures: paths to the shipped datasets (tests never need ../shared)."""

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
