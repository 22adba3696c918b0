"""Covariance matching (Nunez et al., paper IV-B): Foerstner distance and LM pose/scale."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pointshape.errors import InputError
from pointshape.frames import matrix_from_euler_zyx
from pointshape.primitives import (
    SHAPES,
    forstner_distance,
    ideal_covariance,
    match_all,
    match_covariance,
)
from pointshape.sim.training import sample_cylinder

#: Tolerances, in one place.
EXACT = 1e-9  # distances / relative scales for exactly constructed covariances
AXIS_DEG_SAMPLED = 2.0  # axis from the covariance of 2,000 noisy points

R_TRUE = Rotation.from_euler("ZYX", [0.3, -0.5, 1.1]).as_matrix()


def _spd(rng, n=3):
    a = rng.standard_normal((n, n))
    return a @ a.T + 0.1 * np.eye(n)


def _angle_deg(u, v):
    """Angle between two lines (sign-free), accurate near 0."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v)), abs(float(u @ v))))


# ------------------------------------------------------------------ distance
def test_forstner_known_answers():
    assert forstner_distance(np.diag([np.e, 1, 1]), np.eye(3)) == pytest.approx(1.0, abs=EXACT)
    assert forstner_distance(np.diag([np.e**2, np.e, 1]), np.eye(3)) == pytest.approx(
        np.sqrt(5.0), abs=EXACT
    )
    # a scalar multiple: every ln(lambda) = ln(c)
    assert forstner_distance(4 * np.eye(3), np.eye(3)) == pytest.approx(np.sqrt(3) * np.log(4))


def test_forstner_metric_properties():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b, c = _spd(rng), _spd(rng), _spd(rng)
        dab = forstner_distance(a, b)
        assert dab == pytest.approx(forstner_distance(b, a), rel=1e-9)  # symmetric
        assert forstner_distance(a, a) == pytest.approx(0.0, abs=1e-7)  # zero on equal
        A = rng.standard_normal((3, 3)) + 3 * np.eye(3)  # congruence
        assert forstner_distance(A @ a @ A.T, A @ b @ A.T) == pytest.approx(dab, rel=1e-7)
        assert dab <= forstner_distance(a, c) + forstner_distance(c, b) + 1e-9  # triangle


@pytest.mark.parametrize(
    ("S1", "match"),
    [
        (np.diag([1.0, 1.0, 0.0]), "singular"),
        (np.eye(2), r"shape \(3, 3\)"),
        (np.diag([1.0, np.nan, 1.0]), "NaN"),
        (np.array([[1.0, 2, 0], [0, 1, 0], [0, 0, 1]]), "not symmetric"),
    ],
)
def test_forstner_bad_input(S1, match):
    with pytest.raises(InputError, match=match):
        forstner_distance(S1, np.eye(3))


def test_ideal_covariances():
    np.testing.assert_allclose(ideal_covariance("sphere", (3, 3, 3)), 3.0 * np.eye(3))
    np.testing.assert_allclose(ideal_covariance("cylinder", (2, 2, 6)), np.diag([2, 2, 3.0]))
    np.testing.assert_allclose(
        ideal_covariance("plane", (6, 3, 0), noise_floor=0.5), np.diag([3, 0.75, 0.5])
    )
    # a cylinder with h = sqrt(6) r has the covariance of a sphere (of radius sqrt(1.5) r)
    R = np.sqrt(1.5)
    np.testing.assert_allclose(
        ideal_covariance("cylinder", (1, 1, np.sqrt(6))), ideal_covariance("sphere", (R, R, R))
    )
    with pytest.raises(InputError, match="unknown shape 'cube'"):
        ideal_covariance("cube")
    with pytest.raises(InputError, match="scale"):
        ideal_covariance("sphere", (1, -1, 1))


# ------------------------------------------------------------------ matching
@pytest.mark.parametrize(
    ("shape", "scale"),
    [
        ("cylinder", (0.03, 0.03, 0.20)),  # long: axis = largest eigenvector
        ("cylinder", (0.05, 0.05, 0.02)),  # short: axis = smallest eigenvector
        ("plane", (0.30, 0.10, 0.0)),
        ("sphere", (0.05, 0.05, 0.05)),
    ],
)
def test_recovers_rotation_and_scale(shape, scale):
    cov = R_TRUE @ ideal_covariance(shape, scale) @ R_TRUE.T
    m = match_covariance(cov, shape)
    assert m.shape == shape
    assert m.rotation.shape == (3, 3) and m.euler_zyx.shape == (3,) and m.scale.shape == (3,)
    assert m.distance == pytest.approx(0.0, abs=EXACT)
    np.testing.assert_allclose(m.scale, scale, rtol=EXACT, atol=EXACT)
    np.testing.assert_allclose(m.model_covariance(), cov, atol=EXACT * np.abs(cov).max())
    np.testing.assert_allclose(matrix_from_euler_zyx(m.euler_zyx), m.rotation, atol=1e-12)
    assert np.linalg.det(m.rotation) == pytest.approx(1.0)
    if shape != "sphere":  # the cylinder axis / plane normal, up to sign
        assert _angle_deg(m.rotation[:, 2], R_TRUE[:, 2]) < 1e-6
    if shape == "plane":  # a >= b: the long side is the first axis
        assert _angle_deg(m.rotation[:, 0], R_TRUE[:, 0]) < 1e-6


@pytest.mark.parametrize("shape", ["cylinder", "plane"])
def test_levenberg_marquardt_converges_from_a_perturbed_start(shape):
    scale = (0.04, 0.04, 0.25) if shape == "cylinder" else (0.3, 0.1, 0.0)
    cov = R_TRUE @ ideal_covariance(shape, scale) @ R_TRUE.T
    tilt = Rotation.from_euler("ZYX", [0.3, 0.2, -0.25]).as_matrix()  # about 25 degrees
    start = (R_TRUE @ tilt, np.array(scale) * 1.5 + 0.01)
    m = match_covariance(cov, shape, init=start)
    assert m.nfev > 5  # LM did iterate
    assert m.distance == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(m.scale, scale, rtol=1e-6, atol=1e-9)
    assert _angle_deg(m.rotation[:, 2], R_TRUE[:, 2]) < 1e-4


def test_written_out_euler_matrix_is_the_frames_one():
    from pointshape.primitives.matching import _rot_zyx

    for a in np.random.default_rng(0).uniform(-np.pi, np.pi, (20, 3)):
        np.testing.assert_allclose(_rot_zyx(a), matrix_from_euler_zyx(a), atol=1e-15)


def test_match_all_gives_d_psi():
    cyl = R_TRUE @ ideal_covariance("cylinder", (0.03, 0.03, 0.3)) @ R_TRUE.T
    d = {k: m.distance for k, m in match_all(cyl).items()}
    assert tuple(d) == SHAPES
    assert min(d, key=d.get) == "cylinder" and d["sphere"] > 1 and d["plane"] > 1
    # a sphere's covariance is also a cylinder's (h = sqrt(6) r): both distances are 0
    d = {k: m.distance for k, m in match_all(np.eye(3) * 0.01).items()}
    assert d["sphere"] == pytest.approx(0, abs=EXACT)
    assert d["cylinder"] == pytest.approx(0, abs=EXACT)
    assert d["plane"] > 5


def test_noise_floor_gives_the_plane_thickness_distance():
    eps, thick = 1e-6, 4e-6
    cov = R_TRUE @ np.diag([0.3**2 / 12, 0.1**2 / 12, thick]) @ R_TRUE.T
    m = match_covariance(cov, "plane", noise_floor=eps)
    assert m.noise_floor == eps
    assert m.distance == pytest.approx(np.log(1 + thick / eps), rel=1e-9)
    # exactly planar points (singular covariance) are matched, at distance 0
    flat = R_TRUE @ np.diag([0.3**2 / 12, 0.1**2 / 12, 0.0]) @ R_TRUE.T
    assert match_covariance(flat, "plane").distance == pytest.approx(0.0, abs=EXACT)


def test_sampled_cylinder_axis():
    rng = np.random.default_rng(3)
    pts = sample_cylinder(2000, 0.04, 0.25, rng) @ R_TRUE.T + 0.001 * rng.standard_normal((2000, 3))
    m = match_all(np.cov(pts.T))
    assert min(m, key=lambda k: m[k].distance) == "cylinder"
    assert _angle_deg(m["cylinder"].rotation[:, 2], R_TRUE[:, 2]) < AXIS_DEG_SAMPLED
    assert m["cylinder"].scale[0] == pytest.approx(0.04, rel=0.05)
    assert m["cylinder"].scale[2] == pytest.approx(0.25, rel=0.05)
    js = m["cylinder"].to_json()
    assert set(js) >= {"rotation", "euler_zyx", "scale", "distance"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cov": np.zeros((3, 3)), "shape": "plane"}, "zero covariance"),
        ({"cov": np.eye(3), "shape": "cone"}, "unknown shape 'cone'"),
        ({"cov": np.eye(3), "shape": "plane", "noise_floor": -1.0}, "noise_floor"),
        ({"cov": np.eye(3), "shape": "plane", "floor_fraction": 0.0}, "floor_fraction"),
        ({"cov": np.eye(3), "shape": "plane", "init": "random"}, "init"),
        ({"cov": np.eye(3), "shape": "plane", "init": (np.eye(2), (1, 1, 1))}, "init rotation"),
        ({"cov": np.eye(3), "shape": "plane", "init": (np.eye(3), (1, 0, 1))}, "init scale"),
        ({"cov": np.ones((3, 4)), "shape": "plane"}, r"shape \(3, 3\)"),
    ],
)
def test_match_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        match_covariance(**kwargs)


# -- start from a fitted frame, axis held (issue 11) -----------------------------------


def test_about_axis_holds_the_start_axis_and_recovers_the_rest():
    R = matrix_from_euler_zyx([0.4, -0.3, 0.2])
    cov = R @ np.diag([0.04**2 / 2, 0.04**2 / 2, 0.12**2 / 12]) @ R.T
    # the start: right axis, wrong angle about it, wrong scales
    R0 = R @ matrix_from_euler_zyx([1.0, 0.0, 0.0])
    m = match_covariance(
        cov, "cylinder", init=(R0, np.array([0.02, 0.02, 0.2])), rotation="about_axis"
    )
    np.testing.assert_allclose(m.rotation[:, 2], R[:, 2], atol=1e-12)
    np.testing.assert_allclose(m.scale, [0.04, 0.04, 0.12], rtol=1e-6)
    assert m.distance < 1e-6
    # with a tilted start axis, the axis stays where it was put (the free match would not)
    tilt = R @ matrix_from_euler_zyx([0.0, 0.3, 0.0])
    held = match_covariance(
        cov, "cylinder", init=(tilt, np.array([0.04, 0.04, 0.12])), rotation="about_axis"
    )
    np.testing.assert_allclose(held.rotation[:, 2], tilt[:, 2], atol=1e-12)
    assert held.distance > 0.1
    free = match_covariance(cov, "cylinder")  # the paper's eigenvector start
    assert abs(abs(free.rotation[:, 2] @ R[:, 2]) - 1) < 1e-9


def test_about_axis_plane_and_bad_value():
    R = matrix_from_euler_zyx([0.1, 0.5, -0.2])
    cov = R @ np.diag([0.3**2 / 12, 0.2**2 / 12, 0.0]) @ R.T
    m = match_covariance(cov, "plane", init=(R, np.array([0.1, 0.1, 0.0])), rotation="about_axis")
    np.testing.assert_allclose(np.abs(m.rotation[:, 2] @ R[:, 2]), 1.0, atol=1e-12)
    np.testing.assert_allclose(m.scale[:2], [0.3, 0.2], rtol=1e-4)
    with pytest.raises(InputError, match="about_axis"):
        match_covariance(cov, "plane", rotation="sideways")
