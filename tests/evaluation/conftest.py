"""Shared fixtures and tolerances of the evaluation tests."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from pointshape.evaluation import true_shape
from pointshape.sim.objects import object_from_mapping

#: Tolerances of the evaluation tests, in one place.
TOL = SimpleNamespace(
    zero_m=2e-6,  # distance of a true-surface mesh to the truth (float32 raycasting, facets)
    facet_m=5e-5,  # an independent Open3D mesh of the same cylinder (chordal error)
)


@pytest.fixture(scope="session")
def tol() -> SimpleNamespace:
    return TOL


def can_object():
    """A can: cylinder r 40 mm, h 100 mm, standing on z = 0 at x = 0.4."""
    return object_from_mapping(
        {
            "name": "can",
            "pose": {"position": [0.4, 0.0, 0.0]},
            "primitives": [
                {
                    "type": "cylinder",
                    "name": "body",
                    "center": [0.0, 0.0, 0.05],
                    "radius": 0.04,
                    "height": 0.10,
                }
            ],
        }
    )


@pytest.fixture(scope="session")
def can_truth():
    return true_shape(can_object())
