"""Random synthetic training shapes: determinism, the protocol's ranges, uniform surfaces."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.primitives.features import eigen_features, segment_features
from pointshape.primitives.matching import ideal_covariance
from pointshape.sim.training import (
    BLOCK_SIZE,
    PAPER_PROTOCOL,
    SHAPE_CLASSES,
    RandomShapes,
    ShapeProtocol,
    random_batch,
    random_shape,
    rms_radius,
    sample_cylinder,
    sample_rectangle,
    sample_sphere,
)

#: Tolerances, in one place.
COV_REL = 0.03  # sample covariance of 50,000 uniform surface points vs the ideal one
NOISE_REL = 0.05  # measured noise std vs the drawn one (20,000 points)
ROUNDING = 1e-9  # features in the shape frame vs the world frame


def test_smoke_and_labels():
    shapes = RandomShapes(7, random_state=5)
    assert len(shapes) == 7
    assert shapes.labels.tolist() == [0, 1, 2, 0, 1, 2, 0]
    s = shapes[4]
    assert s.kind == "cylinder" == SHAPE_CLASSES[s.label]
    assert s.points.ndim == 2 and s.points.shape[1] == 3
    assert len(shapes[2:5]) == 3 and shapes[-1].kind == "sphere"
    assert sum(1 for _ in shapes) == 7


def test_deterministic_and_seed_dependent():
    a, b, c = (RandomShapes(10, random_state=s) for s in (3, 3, 4))
    for i in range(10):
        np.testing.assert_array_equal(a[i].points, b[i].points)
    assert not np.array_equal(a[0].points, c[0].points)


def test_shape_does_not_depend_on_set_length():
    short = RandomShapes(BLOCK_SIZE + 100, random_state=2)
    long = RandomShapes(3 * BLOCK_SIZE, random_state=2)
    for i in (0, BLOCK_SIZE - 1, BLOCK_SIZE, BLOCK_SIZE + 99):
        np.testing.assert_array_equal(short[i].points, long[i].points)


def test_protocol_ranges():
    shapes = RandomShapes(BLOCK_SIZE, random_state=0)
    batch = shapes.block(0)
    p = PAPER_PROTOCOL
    assert batch.counts.min() >= p.n_points[0] and batch.counts.max() <= p.n_points[1]
    cyl, pl = batch.labels == 1, batch.labels == 2
    assert np.all(
        (batch.aspect[cyl] >= p.cylinder_aspect[0]) & (batch.aspect[cyl] <= p.cylinder_aspect[1])
    )
    assert np.all((batch.aspect[pl] >= p.plane_aspect[0]) & (batch.aspect[pl] <= p.plane_aspect[1]))
    assert np.all(batch.aspect[batch.labels == 0] == 1.0)
    frac = batch.noise_std / rms_radius(batch.labels, batch.size, batch.aspect)
    assert np.all((frac >= p.noise[0]) & (frac <= p.noise[1]))
    np.testing.assert_allclose(np.linalg.det(batch.rotation), 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("label", "points", "scale"),
    [
        (0, lambda r: sample_sphere(50_000, 0.3, r), (0.3, 0.3, 0.3)),
        (1, lambda r: sample_cylinder(50_000, 0.2, 1.0, r), (0.2, 0.2, 1.0)),
        (2, lambda r: sample_rectangle(50_000, 0.8, 0.5, r), (0.8, 0.5, 0.0)),
    ],
)
def test_surfaces_are_uniform(label, points, scale):
    """Uniform sampling: the sample covariance is the ideal covariance of the matching."""
    pts = points(np.random.default_rng(1))
    shape = SHAPE_CLASSES[label]
    ideal = ideal_covariance(shape, scale)
    cov = np.cov(pts.T, bias=True)
    np.testing.assert_allclose(cov, ideal, atol=COV_REL * np.abs(ideal).max())
    # RMS radius = sqrt(trace of the ideal covariance): the protocol's noise scale
    aspect = {0: 1.0, 1: scale[2] / (2 * scale[0]), 2: scale[1] / scale[0]}[label]
    assert rms_radius(label, scale[0], aspect) == pytest.approx(np.sqrt(np.trace(ideal)))


def test_noise_has_the_drawn_std():
    proto = ShapeProtocol(n_points=(20_000, 20_000), noise=(0.04, 0.04))
    s = random_shape(0, np.random.default_rng(0), proto)  # a sphere: radial residuals
    resid = np.linalg.norm(s.points - s.center, axis=1) - s.size
    assert resid.std() == pytest.approx(s.noise_std, rel=NOISE_REL)
    assert s.noise_std == pytest.approx(0.04 * s.size)


def test_world_points_are_the_local_points_moved():
    batch = RandomShapes(30, random_state=9).block(0)
    f_local, _ = segment_features(batch.local_points, batch.segment_counts(), "extended")
    for j in range(30):
        seg = int(np.flatnonzero(batch.order == j)[0])
        np.testing.assert_allclose(
            eigen_features(batch.shape(j).points, "extended"), f_local[seg], atol=ROUNDING
        )


def test_with_protocol_changes_only_that():
    shapes = RandomShapes(6, random_state=1).with_protocol(n_points=(50, 50))
    assert all(len(s.points) == 50 for s in shapes)
    assert shapes.protocol.noise == PAPER_PROTOCOL.noise


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"noise": (0.05, 0.01)}, "noise"),
        ({"plane_aspect": (0.5, 1.5)}, "plane_aspect"),
        ({"n_points": (1, 10)}, "n_points"),
        ({"size": (0.0, 1.0)}, "size"),
        ({"cylinder_aspect": (np.nan, 1.0)}, "cylinder_aspect"),
    ],
)
def test_bad_protocol(kwargs, match):
    with pytest.raises(InputError, match=match):
        ShapeProtocol(**kwargs)


def test_bad_arguments():
    with pytest.raises(InputError, match="positive integer"):
        RandomShapes(0)
    with pytest.raises(InputError, match="non-negative integer"):
        RandomShapes(5, random_state=-1)
    with pytest.raises(InputError, match="ShapeProtocol"):
        RandomShapes(5, protocol={"noise": (0, 1)})
    with pytest.raises(IndexError):
        RandomShapes(5)[5]
    with pytest.raises(InputError, match="label must be 0, 1 or 2"):
        random_shape(3, np.random.default_rng(0))
    with pytest.raises(InputError, match="labels"):
        random_batch([0, 4], np.random.default_rng(0))
