"""Benchmarks of the rigid-transform solver against its peers, measured in the same run.

Run: ``.venv/bin/pytest tests/benchmarks/test_rigid.py --benchmark-enable -s``

Peers: SciPy's ``Rotation.align_vectors`` (Kabsch on centred points) and Open3D's
``TransformationEstimationPointToPoint`` (Umeyama), on the same correspondences.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pointshape.calibration.rigid import estimate_rigid_transform, ransac_rigid_transform


def _data(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-1, 1, 3)
    src = rng.uniform(-0.3, 0.3, size=(n, 3))
    dst = src @ T[:3, :3].T + T[:3, 3] + rng.normal(scale=0.0008, size=(n, 3))
    return src, dst


def _scipy(src, dst):
    sc, dc = src.mean(0), dst.mean(0)
    rot, _ = Rotation.align_vectors(dst - dc, src - sc)
    T = np.eye(4)
    T[:3, :3] = rot.as_matrix()
    T[:3, 3] = dc - T[:3, :3] @ sc
    return T


def _open3d_setup(src, dst):
    import open3d as o3d

    n = src.shape[0]
    a = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src))
    b = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(dst))
    corr = o3d.utility.Vector2iVector(np.c_[np.arange(n), np.arange(n)].astype(np.int32))
    est = o3d.pipelines.registration.TransformationEstimationPointToPoint()
    return lambda: est.compute_transformation(a, b, corr)


@pytest.mark.parametrize("n", [25, 10_000])
def test_arun_vs_peers(timer, benchmark, n):
    src, dst = _data(n)
    ours = benchmark(estimate_rigid_transform, src, dst)
    np.testing.assert_allclose(ours, _scipy(src, dst), atol=1e-9)
    t_ours = timer(lambda: estimate_rigid_transform(src, dst), repeats=200)
    t_scipy = timer(lambda: _scipy(src, dst), repeats=200)
    o3d_fn = _open3d_setup(src, dst)  # clouds built outside the timing (favours Open3D)
    t_o3d = timer(o3d_fn, repeats=200)
    print(
        f"\nArun n={n}: ours {t_ours * 1e6:.1f} us, scipy align_vectors {t_scipy * 1e6:.1f} us "
        f"(ratio ours/scipy {t_ours / t_scipy:.2f}), Open3D point-to-point {t_o3d * 1e6:.1f} us "
        f"(ratio ours/open3d {t_ours / t_o3d:.2f})"
    )


def test_ransac_25_pairs(timer, benchmark):
    src, dst = _data(25)
    dst[:5] += 0.05
    A2B, mask = benchmark(ransac_rigid_transform, src, dst, 0.004)
    assert mask.sum() == 20
    t_ransac = timer(lambda: ransac_rigid_transform(src, dst, 0.004), repeats=20)
    t_plain = timer(lambda: estimate_rigid_transform(src, dst), repeats=200)
    print(
        f"\nRANSAC 25 pairs, 20% outliers: {t_ransac * 1e3:.2f} ms "
        f"({t_ransac / t_plain:.0f}x one least-squares fit)"
    )
