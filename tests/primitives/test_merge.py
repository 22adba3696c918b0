"""Merging over-segmented components into whole primitives (synthetic traces, known answers).

The over-segmentation is made here with k-means (seeded), so these tests do not depend on
the MDL mixture; ``test_retrieval.py`` runs the whole chain on the simulator's recordings.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.cluster import KMeans

from pointshape.errors import InputError
from pointshape.primitives.merge import (
    PrimitiveMerger,
    cylinder_coverage,
    cylinder_profile,
    robust_scale,
    sphere_coverage,
)
from pointshape.primitives.model import Primitive

NOISE = 4.6e-4  # per axis: the tracker's 0.8 mm 3-D RMS floor


def _angle_deg(a, b) -> float:
    c = abs(float(np.dot(a, b)))
    return float(np.degrees(np.arccos(min(c, 1.0))))


def _trace(t, surface, rng, noise=NOISE):
    """Two antipodal fingertips sweeping a surface of revolution ``r(z)``."""
    ph = (t / t[-1] * 4) % 2
    s = np.where(ph < 1, ph, 2 - ph)  # four sweeps up and down
    th = 2 * np.pi * t / 4.0
    pts = np.vstack([surface(s, th), surface(s, th + np.pi)])
    return pts + rng.normal(scale=noise, size=pts.shape)


def bottle(seed=0):
    """Body r 3.7 cm (z 0..21 cm), conical shoulder to r 1.5 cm (21..25), neck (25..34)."""
    rng = np.random.default_rng(seed)

    def surface(s, th):
        z = 0.005 + 0.33 * s
        r = np.interp(z, [0.0, 0.21, 0.25, 0.34], [0.037, 0.037, 0.015, 0.015])
        return np.column_stack([0.4 + r * np.cos(th), r * np.sin(th), z])

    return _trace(np.linspace(0, 60, 900), surface, rng)


def tilted_can(seed=1):
    rng = np.random.default_rng(seed)
    a = np.radians(25)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def surface(s, th):
        p = np.column_stack([0.033 * np.cos(th), 0.033 * np.sin(th), 0.11 * s - 0.055])
        return p @ R.T + [0.4, 0.0, 0.08]

    return _trace(np.linspace(0, 60, 900), surface, rng), R[:, 2]


def ball(seed=2):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 60, 900)
    lat = np.arcsin(0.95 * np.sin(2 * np.pi * t / 30))
    lon = 2 * np.pi * t / 4

    def s(la, lo):
        return np.column_stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)])

    pts = 0.04 * np.vstack([s(lat, lon), s(-lat, lon + np.pi)]) + [0.4, 0.0, 0.1]
    return pts + rng.normal(scale=NOISE, size=pts.shape)


def board(seed=3, rim=True):
    """Both faces of a 30 x 20 x 1.5 cm board, and a stroke along one rim."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 60, 900)
    u, v = 0.15 * np.sin(2 * np.pi * t / 7), 0.1 * np.sin(2 * np.pi * t / 23)
    parts = [
        np.column_stack([u, v, np.full_like(u, 0.0075)]),
        np.column_stack([u, v, np.full_like(u, -0.0075)]),
    ]
    if rim:
        ru = np.linspace(-0.14, 0.14, 150)
        parts.append(
            np.column_stack([ru, np.full_like(ru, 0.1), 0.006 * np.sin(np.linspace(0, 40, 150))])
        )
    pts = np.vstack(parts) + [0.4, 0.0, 0.1]
    return pts + rng.normal(scale=NOISE, size=pts.shape)


def oversegment(x, k, seed=0):
    return KMeans(n_clusters=k, n_init=1, random_state=seed).fit_predict(x)


# ------------------------------------------------------------------ whole primitives
def test_bottle_gives_body_and_neck_only():
    x = bottle()
    m = PrimitiveMerger().fit(x, oversegment(x, 16))
    assert [p.type for p in m.primitives_] == ["cylinder", "cylinder"]
    body, neck = m.primitives_
    assert abs(body.radius - 0.037) < 1.5e-3 and abs(neck.radius - 0.015) < 1.5e-3
    assert _angle_deg(body.axis, [0, 0, 1]) < 2 and _angle_deg(neck.axis, [0, 0, 1]) < 2
    # the shoulder (z 0.21..0.25) is not a primitive: most of it stays unexplained
    shoulder = (x[:, 2] > 0.215) & (x[:, 2] < 0.245)
    assert np.mean(m.labels_[shoulder] == -1) > 0.6


def test_tilted_can_is_one_cylinder():
    x, axis = tilted_can()
    m = PrimitiveMerger().fit(x, oversegment(x, 12))
    assert [p.type for p in m.primitives_] == ["cylinder"]
    (can,) = m.primitives_
    assert abs(can.radius - 0.033) < 1.5e-3
    assert _angle_deg(can.axis, axis) < 2
    assert abs(can.height - 0.11) < 5e-3


def test_ball_is_one_sphere_from_many_patches():
    x = ball()
    m = PrimitiveMerger().fit(x, oversegment(x, 9))
    assert [p.type for p in m.primitives_] == ["sphere"]
    assert abs(m.primitives_[0].radius - 0.04) < 1.5e-3
    assert len(m.merges_) == 8
    assert sorted(m.primitives_[0].components) == list(range(9))


def test_board_is_one_two_faced_plane_with_its_rim():
    x = board()
    m = PrimitiveMerger().fit(x, oversegment(x, 12))
    assert [p.type for p in m.primitives_] == ["plane"]
    (b,) = m.primitives_
    assert _angle_deg(b.normal, [0, 0, 1]) < 2
    assert b.thickness == pytest.approx(0.015, abs=1e-3)
    assert abs(b.center[2] - 0.1) < 1e-3  # the mid-surface
    rim = slice(1800, None)
    assert np.mean(m.labels_[rim] == 0) > 0.8  # the rim belongs to the board's box


def test_noise_estimate_and_labels():
    x = ball()
    labels = oversegment(x, 9)
    labels[:20] = -1  # marked outliers stay out
    m = PrimitiveMerger().fit(x, labels)
    assert m.noise_ == pytest.approx(NOISE, rel=0.25)
    assert m.labels_.shape == (len(x),) and m.labels_.dtype == np.int64
    assert np.all(m.labels_[:20] == -1)
    assert set(np.unique(m.labels_)) <= {-1, 0}


def test_given_noise_is_used():
    x = ball()
    m = PrimitiveMerger(noise=1e-3).fit(x, oversegment(x, 9))
    assert m.noise_ == 1e-3


def test_stray_points_on_a_surface_extension_are_trimmed():
    x, axis = tilted_can()
    # an "approach path" crossing the can's (infinite) surface 15 cm beyond its end
    far = x[:40] + 0.15 * axis
    xx = np.vstack([x, far])
    labels = oversegment(xx, 12)
    m = PrimitiveMerger().fit(xx, labels)
    assert abs(m.primitives_[0].height - 0.11) < 5e-3
    assert np.all(m.labels_[len(x) :] == -1)


def test_reproducible():
    x = bottle()
    labels = oversegment(x, 16)
    a = PrimitiveMerger(random_state=3).fit(x, labels)
    b = PrimitiveMerger(random_state=3).fit(x, labels)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    assert [p.radius for p in a.primitives_] == [p.radius for p in b.primitives_]


def test_no_primitive_in_a_volume():
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.05, 0.05, (600, 3))
    m = PrimitiveMerger(noise=5e-4).fit(x, oversegment(x, 6))
    assert m.primitives_ == []
    assert np.all(m.labels_ == -1)
    assert len(m.rejected_) == len(m.groups_)


# ------------------------------------------------------------------ helpers
def test_robust_scale_known_answers():
    r = np.random.default_rng(0).normal(scale=2e-3, size=20000)
    assert robust_scale(r) == pytest.approx(2e-3, rel=0.03)
    r[:2000] = 1.0  # 10 % gross outliers barely move it
    assert robust_scale(r) == pytest.approx(2e-3, rel=0.2)


def test_coverages_known_answers():
    s = Primitive(type="sphere", center=np.zeros(3), radius=1.0)
    d = np.random.default_rng(0).normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert sphere_coverage(d, s) == pytest.approx(1.0)
    assert sphere_coverage(d[d[:, 2] > 0], s) == pytest.approx(0.5)
    c = Primitive(
        type="cylinder",
        center=np.zeros(3),
        axis=np.array([0, 0, 1.0]),
        radius=1.0,
        height=1.0,
        frame=np.eye(3),
    )
    th = np.random.default_rng(1).uniform(0, np.pi / 2, 5000)
    quarter = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])
    assert cylinder_coverage(quarter, c) == pytest.approx(0.25)


def test_cylinder_profile_known_answers():
    """Slice radii along the axis: constant on a cylinder (a quarter turn, noisy), the
    mean radius of each slice on a full turn of a cone (radius growing along the axis)."""
    rng = np.random.default_rng(4)
    c = Primitive(
        type="cylinder",
        center=np.zeros(3),
        axis=np.array([0, 0, 1.0]),
        radius=0.05,
        height=0.2,
        frame=np.eye(3),
    )
    z = np.sort(rng.uniform(-0.1, 0.1, 2000))
    for r, expected, turn in (
        (np.full_like(z, 0.05), np.full(5, 0.05), np.pi / 2),
        (0.06 + 0.2 * z, None, 2 * np.pi),
    ):
        th = rng.uniform(0, turn, 2000)
        x = np.column_stack([r * np.cos(th), r * np.sin(th), z])
        radii, se, off, se_off = cylinder_profile(
            x + rng.normal(0, 2e-4, x.shape), c, with_errors=True
        )
        if expected is None:  # each slice's mean radius
            expected = [part.mean() for part in np.array_split(r, 5)]
        assert radii == pytest.approx(expected, abs=1.5e-3)
        assert np.all(se > 0) and np.all(se < 2e-3)
        assert np.all(off < 1.5e-3) and np.all(se_off < 2e-3)  # on the axis
    radii = cylinder_profile(x[:20], c)
    assert np.isnan(radii).all()  # slices of 4 points: no circle


def test_bent_tube_is_no_cylinder():
    """A mug handle's patch (a torus: tube r 7 mm bent round 30 mm, 80 degrees of it) is
    round in every slice but its slice centres leave a straight axis (about 2 mm at the
    ends and the middle): no cylinder; without the profile check it is one (r 7.0 mm)."""
    rng = np.random.default_rng(7)
    phi, th = rng.uniform(-0.7, 0.7, 1500), rng.uniform(0, 2 * np.pi, 1500)
    ring = 0.03 + 0.007 * np.cos(th)
    x = np.column_stack([ring * np.cos(phi), ring * np.sin(phi), 0.007 * np.sin(th)])
    x += rng.normal(scale=NOISE, size=x.shape)
    labels = np.zeros(len(x), dtype=int)
    m = PrimitiveMerger().fit(x, labels)
    assert m.primitives_ == [] and "axis not straight" in m.rejected_[-1]["reason"]
    (loose,) = PrimitiveMerger(max_radius_change=None).fit(x, labels).primitives_
    assert loose.type == "cylinder" and abs(loose.radius - 0.007) < 5e-4


# ------------------------------------------------------------------ bad input
def test_bad_input():
    x = ball()
    with pytest.raises(InputError, match="component_labels of shape"):
        PrimitiveMerger().fit(x, np.zeros(10))
    with pytest.raises(InputError, match="shapes must be"):
        PrimitiveMerger(shapes=("cone",)).fit(x, np.zeros(len(x)))
    with pytest.raises(InputError, match="noise must be"):
        PrimitiveMerger(noise=-1.0).fit(x, np.zeros(len(x)))
    with pytest.raises(InputError, match="min_fraction"):
        PrimitiveMerger(min_fraction=1.5).fit(x, np.zeros(len(x)))
    with pytest.raises(InputError, match="n_refine must be an integer >= 1"):
        PrimitiveMerger(n_refine=0).fit(x, np.zeros(len(x)))
    bad = x.copy()
    bad[5, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        PrimitiveMerger().fit(bad, np.zeros(len(x)))


def test_all_outliers_gives_nothing():
    x = ball()
    m = PrimitiveMerger().fit(x, np.full(len(x), -1))
    assert m.primitives_ == [] and np.all(m.labels_ == -1)


def test_decisions_on_a_subset_final_fits_on_every_point():
    """Above max_points, steps 1-4 run on a subset; every point is assigned and the final
    fits use all of them (issue 11)."""
    rng = np.random.default_rng(7)
    th = rng.uniform(0, 2 * np.pi, 30_000)
    z = rng.uniform(0, 0.12, 30_000)
    x = np.column_stack([0.4 + 0.03 * np.cos(th), 0.03 * np.sin(th), z])
    x += rng.normal(scale=NOISE, size=x.shape)
    labels = oversegment(x, 8)
    m = PrimitiveMerger(max_points=2000).fit(x, labels)
    assert [p.type for p in m.primitives_] == ["cylinder"]
    p = m.primitives_[0]
    assert abs(p.radius - 0.03) < 2e-4 and _angle_deg(p.axis, [0, 0, 1]) < 0.5
    assert p.n_points > 0.95 * len(x) and m.labels_.shape == (len(x),)
    with pytest.raises(InputError, match="max_points"):
        PrimitiveMerger(max_points=50).fit(x, labels)


def _arc(rng, radius, lo, hi, n=400, noise=1e-3):
    th = rng.uniform(lo, hi, n)
    z = rng.uniform(0, 0.1, n)
    pts = np.column_stack([radius * np.cos(th), radius * np.sin(th), z])
    return pts + rng.normal(scale=noise, size=pts.shape)


def _joined(parts, noise=1e-3):
    from pointshape.primitives.fitting import fit_cylinder

    m = PrimitiveMerger(min_cylinder_coverage=0.2, noise=noise)
    m._rng, m.noise_, m.noise_floor_, m.merges_ = np.random.default_rng(0), noise, 2e-4, []
    x = np.vstack(parts)
    labels = np.repeat(np.arange(len(parts)), [len(p) for p in parts])
    prims = [fit_cylinder(p, solver="fast") for p in parts]
    return m, m._join_arcs(x, prims, labels)


def test_two_arcs_of_one_cylinder_are_joined():
    """Two arcs of one wall, each fitted alone (PCL's mug: 45.0 and 41.5 mm, the union
    39.4 mm), are refitted as one cylinder; two coaxial cylinders of other radii are not."""
    rng = np.random.default_rng(11)
    m, prims = _joined([_arc(rng, 0.04, 0.0, 0.9), _arc(rng, 0.04, 3.2, 4.1, noise=1.5e-3)])
    assert len(prims) == 1 and abs(prims[0].radius - 0.04) < 1e-3
    assert _angle_deg(prims[0].axis, [0, 0, 1]) < 2.0
    assert m.merges_[-1]["step"] == "join arcs"
    m, prims = _joined([_arc(rng, 0.04, 0.0, 2.0), _arc(rng, 0.02, 3.2, 5.0)])
    assert len(prims) == 2 and not m.merges_


@pytest.mark.parametrize(
    "name, value",
    [
        ("tol", 0.0),
        ("tol", 101.0),
        ("min_fraction", 1.0),
        ("reject_cones_deg", 95.0),
        ("max_radius_change", 0.0),
        ("n_refine", 11),
        ("min_points", 5),
        ("max_points", 50),
        ("noise", -1e-3),
    ],
)
def test_bounds_are_written_once(name, value):
    """The merger and the pipeline step reject the same values (issue 9: they had drifted:
    the step refused reject_cones_deg=95, the merger took it)."""
    from pydantic import ValidationError

    from pointshape.pipeline.steps.shape import MergeRules

    x = ball()
    with pytest.raises(InputError, match=name):
        PrimitiveMerger(**{name: value}).fit(x, np.zeros(len(x), dtype=int))
    with pytest.raises(ValidationError, match=name):
        MergeRules(**{name: value})
