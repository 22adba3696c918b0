"""Tests of the Arun/Kabsch rigid transform and its RANSAC wrapper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pointshape.calibration.rigid import (
    estimate_rigid_transform,
    ransac_rigid_transform,
    residuals,
    rms_error,
)
from pointshape.errors import InputError, PointshapeError

# Tolerances in one place.
EXACT_M = 1e-10
EXACT_ROT = 1e-10


def _random_transform(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    T[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    return T


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def test_smoke():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(10, 3))
    A2B = estimate_rigid_transform(src, src)
    np.testing.assert_allclose(A2B, np.eye(4), atol=EXACT_ROT)


def test_shapes():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(7, 3))
    T = _random_transform(rng)
    A2B = estimate_rigid_transform(src, _apply(T, src))
    assert A2B.shape == (4, 4)
    assert A2B.dtype == np.float64
    np.testing.assert_array_equal(A2B[3], [0, 0, 0, 1])
    assert residuals(A2B, src, _apply(T, src)).shape == (7,)
    A2B_r, mask = ransac_rigid_transform(src, _apply(T, src), threshold_m=1e-6)
    assert A2B_r.shape == (4, 4) and mask.shape == (7,) and mask.dtype == bool


@pytest.mark.parametrize("seed", range(20))
def test_exact_recovery_of_random_transform(seed):
    rng = np.random.default_rng(seed)
    T = _random_transform(rng)
    src = rng.uniform(-0.3, 0.3, size=(25, 3))
    A2B = estimate_rigid_transform(src, _apply(T, src))
    np.testing.assert_allclose(A2B, T, atol=EXACT_ROT)
    assert rms_error(A2B, src, _apply(T, src)) < EXACT_M


@pytest.mark.parametrize("seed", range(40))
def test_coplanar_set_gives_rotation_not_reflection(seed):
    # A planar marker set: without the determinant-sign fix, SVD returns a
    # reflection for about half of these.
    rng = np.random.default_rng(seed)
    T = _random_transform(rng)
    src = np.c_[rng.uniform(-0.2, 0.2, size=(6, 2)), np.zeros(6)]
    dst = _apply(T, src)
    A2B = estimate_rigid_transform(src, dst)
    assert np.linalg.det(A2B[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(A2B, T, atol=1e-9)


def test_sign_fix_is_needed_on_a_coplanar_set():
    # The naive R = V U^T is a reflection for this set; check the set really
    # exercises the fix (else the test above could pass without it).
    rng = np.random.default_rng(0)
    n_reflections = 0
    for _ in range(40):
        T = _random_transform(rng)
        src = np.c_[rng.uniform(-0.2, 0.2, size=(6, 2)), np.zeros(6)]
        dst = _apply(T, src)
        H = (src - src.mean(0)).T @ (dst - dst.mean(0))
        U, _, Vt = np.linalg.svd(H)
        n_reflections += np.linalg.det(Vt.T @ U.T) < 0
    assert 5 < n_reflections < 35


def test_mirrored_data_gives_best_rotation():
    # dst is a mirror image of src: no rotation fits exactly; the result must
    # still be a proper rotation (the least-squares one among rotations).
    rng = np.random.default_rng(3)
    src = rng.normal(size=(30, 3))
    dst = src * np.array([1.0, 1.0, -1.0])
    A2B = estimate_rigid_transform(src, dst)
    assert np.linalg.det(A2B[:3, :3]) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(5))
def test_matches_scipy_and_open3d(seed):
    import open3d as o3d

    rng = np.random.default_rng(seed)
    T = _random_transform(rng)
    src = rng.uniform(-0.3, 0.3, size=(30, 3))
    dst = _apply(T, src) + rng.normal(scale=0.002, size=(30, 3))
    ours = estimate_rigid_transform(src, dst)
    rot, _ = Rotation.align_vectors(dst - dst.mean(0), src - src.mean(0))
    np.testing.assert_allclose(ours[:3, :3], rot.as_matrix(), atol=1e-9)
    corr = o3d.utility.Vector2iVector(np.c_[np.arange(30), np.arange(30)])
    est = o3d.pipelines.registration.TransformationEstimationPointToPoint()
    o3d_T = est.compute_transformation(
        o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src)),
        o3d.geometry.PointCloud(o3d.utility.Vector3dVector(dst)),
        corr,
    )
    np.testing.assert_allclose(ours, o3d_T, atol=1e-9)


def test_noise_behaviour():
    # Isotropic noise sigma on dst: the fit residual RMS is about
    # sigma * sqrt(3 (n - 2) / n) (6 parameters absorbed of 3n), and the
    # translation error shrinks like sigma / sqrt(n).
    rng = np.random.default_rng(7)
    sigma = 0.001
    errs_rot, errs_t, rmss = {}, {}, {}
    for n in (5, 50, 500):
        rot_e, t_e, rms = [], [], []
        for _ in range(40):
            T = _random_transform(rng)
            src = rng.uniform(-0.25, 0.25, size=(n, 3))
            dst = _apply(T, src) + rng.normal(scale=sigma, size=(n, 3))
            A2B = estimate_rigid_transform(src, dst)
            dR = A2B[:3, :3] @ T[:3, :3].T
            rot_e.append(np.degrees(Rotation.from_matrix(dR).magnitude()))
            t_e.append(
                np.linalg.norm(
                    _apply(A2B, src.mean(0, keepdims=True)) - _apply(T, src.mean(0, keepdims=True))
                )
            )
            rms.append(rms_error(A2B, src, dst))
        errs_rot[n], errs_t[n], rmss[n] = np.mean(rot_e), np.mean(t_e), np.mean(rms)
    assert errs_rot[5] > errs_rot[50] > errs_rot[500]
    assert errs_t[5] > errs_t[50] > errs_t[500]
    # centroid error ~ sigma * sqrt(3/n) * sqrt(8/(3 pi)) (mean of a chi_3)
    assert errs_t[500] == pytest.approx(sigma * np.sqrt(3 / 500) * 0.921, rel=0.25)
    assert rmss[500] == pytest.approx(sigma * np.sqrt(3 * 498 / 500), rel=0.05)


def test_weights():
    rng = np.random.default_rng(11)
    T = _random_transform(rng)
    src = rng.uniform(-0.3, 0.3, size=(12, 3))
    dst = _apply(T, src)
    dst[0] += 1.0  # a wild point
    w = np.ones(12)
    w[0] = 0.0
    np.testing.assert_allclose(estimate_rigid_transform(src, dst, w), T, atol=1e-10)
    unweighted = estimate_rigid_transform(src, dst)
    assert np.abs(unweighted - T).max() > 1e-3


def test_ransac_rejects_outliers():
    rng = np.random.default_rng(5)
    T = _random_transform(rng)
    n = 40
    src = rng.uniform(-0.3, 0.3, size=(n, 3))
    dst = _apply(T, src) + rng.normal(scale=0.0005, size=(n, 3))
    bad = rng.choice(n, size=12, replace=False)
    dst[bad] += rng.uniform(0.02, 0.1, size=(12, 3)) * rng.choice([-1, 1], size=(12, 3))
    A2B, mask = ransac_rigid_transform(src, dst, threshold_m=0.003, random_state=0)
    expected = np.ones(n, bool)
    expected[bad] = False
    np.testing.assert_array_equal(mask, expected)
    assert np.abs(A2B[:3, 3] - T[:3, 3]).max() < 1e-3
    plain = estimate_rigid_transform(src, dst)
    assert rms_error(plain, src[expected], dst[expected]) > 5 * rms_error(
        A2B, src[expected], dst[expected]
    )


def test_ransac_is_seeded():
    rng = np.random.default_rng(9)
    src = rng.normal(size=(20, 3))
    dst = src + rng.normal(scale=0.05, size=(20, 3))
    a = ransac_rigid_transform(src, dst, 0.05, random_state=4)
    b = ransac_rigid_transform(src, dst, 0.05, random_state=4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


# --- bad input -------------------------------------------------------------------------


def test_fewer_than_three_points():
    with pytest.raises(InputError, match="at least 3"):
        estimate_rigid_transform(np.zeros((2, 3)), np.zeros((2, 3)))


def test_collinear_points():
    t = np.linspace(0, 1, 10)[:, None]
    line = t * np.array([[1.0, 2.0, 3.0]])
    with pytest.raises(InputError, match="collinear"):
        estimate_rigid_transform(line, line + 1)


def test_collinear_dst_points():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(6, 3))
    dst = np.linspace(0, 1, 6)[:, None] * np.array([[1.0, 0.0, 0.0]])
    with pytest.raises(InputError, match="dst points are collinear"):
        estimate_rigid_transform(src, dst)


def test_coincident_points():
    with pytest.raises(InputError, match="coincide"):
        estimate_rigid_transform(np.ones((5, 3)), np.ones((5, 3)))


def test_nan_points():
    src = np.random.default_rng(0).normal(size=(5, 3))
    dst = src.copy()
    dst[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN.*row 3"):
        estimate_rigid_transform(src, dst)


@pytest.mark.parametrize(
    ("src", "dst", "match"),
    [
        (np.zeros((5, 2)), np.zeros((5, 2)), r"shape \(n_points, 3\)"),
        (np.zeros((5, 3)), np.zeros((4, 3)), "as many"),
        (np.zeros(3), np.zeros(3), "shape"),
    ],
)
def test_bad_shapes(src, dst, match):
    with pytest.raises(InputError, match=match):
        estimate_rigid_transform(src, dst)


def test_bad_weights():
    src = np.random.default_rng(0).normal(size=(5, 3))
    with pytest.raises(InputError, match="weights of shape"):
        estimate_rigid_transform(src, src, np.ones(4))
    with pytest.raises(InputError, match="non-negative"):
        estimate_rigid_transform(src, src, -np.ones(5))
    with pytest.raises(InputError, match="positive weight"):
        estimate_rigid_transform(src, src, np.r_[1.0, 1.0, 0, 0, 0])


def test_ransac_bad_input():
    src = np.random.default_rng(0).normal(size=(5, 3))
    with pytest.raises(InputError, match="positive RANSAC threshold"):
        ransac_rigid_transform(src, src, threshold_m=0)
    with pytest.raises(InputError, match="max_trials"):
        ransac_rigid_transform(src, src, threshold_m=0.1, max_trials=0)
    far = src + np.random.default_rng(1).normal(scale=10.0, size=(5, 3))
    with pytest.raises(InputError, match="no rigid transform with at least 3 inliers"):
        ransac_rigid_transform(src, far, threshold_m=1e-6, max_trials=50)


def test_errors_are_pointshape_errors():
    with pytest.raises(PointshapeError):
        estimate_rigid_transform([[0, 0, 0]], [[0, 0, 0]])
