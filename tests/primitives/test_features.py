"""Shape features: normalised covariance eigenvalues and the extended set."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pointshape.errors import InputError
from pointshape.primitives import FEATURE_NAMES, MIN_POINTS, eigen_features, features_of_many
from pointshape.primitives.features import check_covariance, segment_features
from pointshape.sim.training import sample_cylinder, sample_rectangle, sample_sphere

#: Tolerances, in one place.
EXACT = 1e-12  # closed-form inputs
SAMPLED = 0.02  # features of 200,000 noise-free uniform samples vs their limits
INVARIANT = 1e-9  # rigid motion / scaling of the same points

N_BIG = 200_000
# Coefficient of variation of the distance of a whole sphere's points to an axis through its
# centre: d = sqrt(r^2 - z^2), z uniform in [-r, r] -> E d = pi r / 4, E d^2 = 2 r^2 / 3.
CV_SPHERE_AXIS = np.sqrt(2.0 / 3.0 - np.pi**2 / 16.0) / (np.pi / 4.0)


@pytest.fixture
def rng():
    return np.random.default_rng(42)


def test_smoke_shapes(rng):
    pts = sample_sphere(300, 0.1, rng)
    paper = eigen_features(pts)
    ext = eigen_features(pts, "extended")
    assert paper.shape == (len(FEATURE_NAMES["paper"]),) == (2,)
    assert ext.shape == (len(FEATURE_NAMES["extended"]),) == (4,)
    np.testing.assert_allclose(ext[:2], paper, atol=EXACT)
    assert np.all((paper >= 0) & (paper <= 1))


def test_covariance_known_answer():
    np.testing.assert_allclose(eigen_features(np.diag([4.0, 1.0, 0.5])), [0.25, 0.125], atol=EXACT)
    # unsorted and rotated: the same eigenvalues
    R = Rotation.from_euler("ZYX", [0.4, -0.3, 1.2]).as_matrix()
    cov = R @ np.diag([1.0, 0.5, 4.0]) @ R.T
    np.testing.assert_allclose(eigen_features(cov), [0.25, 0.125], atol=EXACT)


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        # sphere: isotropic covariance, constant radius, cv to an axis = CV_SPHERE_AXIS
        (lambda r: sample_sphere(N_BIG, 2.0, r), [1.0, 1.0, 0.0, CV_SPHERE_AXIS]),
        # long cylinder h = 6 r: e = 6 r^2 / h^2 = 1/6 twice, constant distance to the axis
        (lambda r: sample_cylinder(N_BIG, 1.0, 6.0, r), [1 / 6, 1 / 6, None, 0.0]),
        # flat ring h = r / 5: e = (1, 2 q^2 / 3) with q = h / (2 r) = 0.1
        (lambda r: sample_cylinder(N_BIG, 1.0, 0.2, r), [1.0, 2 * 0.1**2 / 3, None, 0.0]),
        # h = sqrt(6) r: the covariance of a sphere (the paper's confusion); its principal
        # axes are then arbitrary, so cv_axial says nothing and cv_radial does the work
        (lambda r: sample_cylinder(N_BIG, 1.0, np.sqrt(6.0), r), [1.0, 1.0, None, None]),
        # rectangle 2 x 1: e = ((b / a)^2, 0)
        (lambda r: sample_rectangle(N_BIG, 2.0, 1.0, r), [0.25, 0.0, None, None]),
    ],
)
def test_noise_free_shapes_match_the_closed_forms(rng, make, expected):
    f = eigen_features(make(rng), "extended")
    for got, want in zip(f, expected, strict=True):
        if want is not None:
            assert got == pytest.approx(want, abs=SAMPLED)


def test_extended_features_separate_the_papers_confusions(rng):
    """Sphere-like cylinder and flat ring vs square plate: equal covariance, other cv."""
    sphere = eigen_features(sample_sphere(5000, 1.0, rng), "extended")
    tube = eigen_features(sample_cylinder(5000, 1.0, np.sqrt(6.0), rng), "extended")
    ring = eigen_features(sample_cylinder(5000, 1.0, 0.05, rng), "extended")
    plate = eigen_features(sample_rectangle(5000, 1.0, 1.0, rng), "extended")
    assert abs(sphere[0] - tube[0]) < 0.05 and abs(sphere[1] - tube[1]) < 0.05
    assert tube[2] > 0.1 > sphere[2]  # cv_radial: the tube's radii vary
    assert abs(ring[0] - plate[0]) < 0.05 and ring[1] < 0.01 and plate[1] < 1e-9
    # cv_axial: the ring is at one distance from its axis (up to the sample centroid's offset)
    assert ring[3] < 0.02 < 0.3 < plate[3]


def test_invariant_to_rotation_translation_scale(rng):
    pts = sample_cylinder(500, 0.03, 0.1, rng) + 0.001 * rng.standard_normal((500, 3))
    R = Rotation.random(random_state=rng).as_matrix()
    moved = 3.7 * pts @ R.T + np.array([1e3, -2e3, 5e2])
    for kind in FEATURE_NAMES:
        np.testing.assert_allclose(
            eigen_features(moved, kind), eigen_features(pts, kind), atol=INVARIANT
        )


def test_segment_features_equal_per_cloud_features(rng):
    # ~60 clouds of 10..1500 points: several internal chunks
    clouds = [
        sample_sphere(int(n), 1.0, rng) + rng.standard_normal((int(n), 3)) * 0.05
        for n in rng.integers(MIN_POINTS, 1500, 60)
    ]
    for kind in FEATURE_NAMES:
        seg, eig = segment_features(np.concatenate(clouds), [len(c) for c in clouds], kind)
        one = features_of_many(clouds, kind)
        assert seg.shape == one.shape == (60, len(FEATURE_NAMES[kind]))
        assert eig.shape == (60, 3) and np.all(np.diff(eig, axis=1) <= 0)
        np.testing.assert_allclose(seg, one, atol=1e-10)


def test_segment_features_marks_degenerate_sets_nan():
    pts = np.vstack([np.ones((5, 3)), np.random.default_rng(0).normal(size=(20, 3))])
    f, _ = segment_features(pts, [5, 20], "extended")
    assert np.isnan(f[0]).all() and np.isfinite(f[1]).all()


def test_three_points_are_not_a_covariance():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    with pytest.raises(InputError, match=f"at least {MIN_POINTS} points, got 3"):
        eigen_features(pts, covariance=False)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        (np.ones((50, 3)), "identical"),
        (np.outer(np.linspace(0, 1, 50), [1.0, 2.0, 3.0]) + 1.0, "collinear"),
        (np.zeros((MIN_POINTS - 1, 3)), f"at least {MIN_POINTS} points, got {MIN_POINTS - 1}"),
        (np.zeros((50, 2)), r"shape \(n_points, 3\), got shape \(50, 2\)"),
        (np.where(np.arange(150).reshape(50, 3) == 7, np.nan, 1.0), "NaN"),
    ],
)
def test_bad_points(points, match):
    for kind in FEATURE_NAMES:
        with pytest.raises(InputError, match=match):
            eigen_features(points, kind)


@pytest.mark.parametrize(
    ("cov", "match"),
    [
        (np.zeros((3, 3)), "identical"),
        (np.diag([1.0, 0.0, 0.0]), "collinear"),
        (np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "not symmetric"),
        (np.diag([1.0, 1.0, -1.0]), "not positive semi-definite"),
        (np.diag([1.0, np.nan, 1.0]), "NaN"),
    ],
)
def test_bad_covariance(cov, match):
    with pytest.raises(InputError, match=match):
        eigen_features(cov)


def test_extended_needs_points_and_kind_must_exist():
    with pytest.raises(InputError, match="needs the points"):
        eigen_features(np.eye(3), "extended")
    with pytest.raises(InputError, match="unknown feature kind 'curvy'"):
        eigen_features(np.eye(3), "curvy")
    with pytest.raises(InputError, match=r"shape \(3, 3\)"):
        check_covariance(np.eye(2))


def test_segment_features_bad_counts():
    with pytest.raises(InputError, match="sum to the 10 points"):
        segment_features(np.zeros((10, 3)), [4, 5])
    with pytest.raises(InputError, match="positive"):
        segment_features(np.zeros((10, 3)), [10, 0])
