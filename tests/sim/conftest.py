"""Shared fixtures and tolerances of the simulator tests."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from pointshape.sim import load_object, simulate_exploration

OBJECTS = Path(__file__).resolve().parents[2] / "configs" / "objects"
ALL_OBJECTS = sorted(p.stem for p in OBJECTS.glob("*.yaml"))

#: Tolerances of the simulator tests, in one place (the ``tol`` fixture).
TOLERANCES = SimpleNamespace(
    on_surface_m=1e-9,  # noise-free contacts lie on the primitives
    std_rel=0.06,  # empirical std vs configured std (relative)
    rms_ratio=(0.85, 1.15),  # RMS of (distance to surface / per-axis std) of recorded contacts
)


@pytest.fixture(scope="session")
def tol() -> SimpleNamespace:
    return TOLERANCES


@pytest.fixture(scope="session")
def objects_dir() -> Path:
    return OBJECTS


@pytest.fixture(scope="session")
def bottle():
    return load_object(OBJECTS / "wine_bottle.yaml")


@pytest.fixture(scope="session")
def bottle_sim(bottle):
    return simulate_exploration(bottle, seed=3)


@pytest.fixture(scope="session")
def sims():
    """One default simulation (60 s, 15 Hz, seed 0) of every shipped object."""
    return {
        name: simulate_exploration(load_object(OBJECTS / f"{name}.yaml"), seed=0)
        for name in ALL_OBJECTS
    }
