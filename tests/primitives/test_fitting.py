"""Geometric least-squares fits: known answers, standard errors, robust loss, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.primitives.fitting import fit_cylinder, fit_plane, fit_primitive, fit_sphere

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
NOISE = 5e-4  # metres, per axis
TOL_LEN = 1e-3  # metres: sizes and positions from ~500 noisy points
TOL_DEG = 1.0


def _angle_deg(a, b) -> float:
    c = abs(float(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(c, 1.0))))


def sphere_points(n=600, center=(0.1, -0.2, 0.3), radius=0.05, noise=NOISE, seed=0, cap=None):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    if cap is not None:  # keep directions within `cap` radians of +z
        d = d[d[:, 2] >= np.cos(cap)]
    return np.asarray(center) + radius * d + rng.normal(scale=noise, size=d.shape)


def cylinder_frame(axis):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    e1 = np.cross([0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0], axis)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1), axis


def cylinder_points(
    n=600,
    center=(0.0, 0.1, 0.2),
    axis=(0.3, 0.2, 0.9),
    radius=0.033,
    height=0.12,
    noise=NOISE,
    seed=1,
    arc=2 * np.pi,
):
    rng = np.random.default_rng(seed)
    e1, e2, a = cylinder_frame(axis)
    th = rng.uniform(0, arc, n)
    t = rng.uniform(-height / 2, height / 2, n)
    p = (
        np.asarray(center)
        + radius * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
        + t[:, None] * a
    )
    return p + rng.normal(scale=noise, size=p.shape)


def slab_points(n=800, w=0.3, d=0.2, thickness=0.015, noise=NOISE, seed=2, rim=0):
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-w / 2, w / 2, n), rng.uniform(-d / 2, d / 2, n)
    z = rng.choice([-thickness / 2, thickness / 2], n)
    p = [np.column_stack([u, v, z])]
    if rim:
        ru = rng.uniform(-w / 2, w / 2, rim)
        rz = rng.uniform(-thickness / 2, thickness / 2, rim)
        p.append(np.column_stack([ru, np.full(rim, d / 2), rz]))
    p = np.vstack(p)
    return p + rng.normal(scale=noise, size=p.shape)


# ------------------------------------------------------------------ sphere
def test_sphere_smoke_and_shapes():
    p = fit_sphere(sphere_points())
    assert p.type == "sphere"
    assert p.center.shape == (3,)
    assert set(p.std_errors) == {"radius", "center"}
    assert p.n_points == 600


def test_sphere_known_answer():
    p = fit_sphere(sphere_points())
    np.testing.assert_allclose(p.center, [0.1, -0.2, 0.3], atol=TOL_LEN)
    assert abs(p.radius - 0.05) < TOL_LEN
    assert abs(p.rms - NOISE) < 0.2 * NOISE


def test_sphere_cap_from_algebraic_start():
    # a 60-degree cap: the algebraic (Kasa) start is biased, least squares is not
    p = fit_sphere(sphere_points(n=3000, cap=np.radians(60)))
    assert abs(p.radius - 0.05) < TOL_LEN
    np.testing.assert_allclose(p.center, [0.1, -0.2, 0.3], atol=2 * TOL_LEN)


def test_sphere_standard_error_matches_monte_carlo():
    radii, reported = [], []
    for seed in range(30):
        p = fit_sphere(sphere_points(n=300, seed=seed))
        radii.append(p.radius)
        reported.append(p.std_errors["radius"])
    # for a full sphere sigma_r = sigma / sqrt(n)
    assert np.mean(reported) == pytest.approx(NOISE / np.sqrt(300), rel=0.1)
    assert np.std(radii) == pytest.approx(np.mean(reported), rel=0.4)


def test_sphere_robust_loss_resists_outliers():
    x = sphere_points(n=500)
    rng = np.random.default_rng(5)
    outl = np.array([0.1, -0.2, 0.3]) + rng.uniform(-0.02, 0.02, (60, 3))  # inside the ball
    x = np.vstack([x, outl])
    plain = fit_sphere(x)
    robust = fit_sphere(x, loss="soft_l1")
    assert abs(plain.radius - 0.05) > 2e-3
    assert abs(robust.radius - 0.05) < TOL_LEN


def test_sphere_pcl_noisy_slice():
    # PCL's test_non_linear.cpp: centre (0.998776, 0.752023, 1.24558), r 0.0536238, each +-1e-2
    from pointshape.cloud import points_of
    from pointshape.io.clouds import read_cloud

    pts = points_of(read_cloud(DATASETS / "pcl" / "noisy_slice_displaced.pcd"))
    p = fit_sphere(pts, loss="soft_l1")
    np.testing.assert_allclose(p.center, [0.998776, 0.752023, 1.24558], atol=1e-2)
    assert abs(p.radius - 0.0536238) < 1e-2


# ------------------------------------------------------------------ cylinder
def test_cylinder_known_answer():
    x = cylinder_points()
    p = fit_cylinder(x)
    assert p.type == "cylinder"
    assert _angle_deg(p.axis, [0.3, 0.2, 0.9]) < 0.5
    assert abs(p.radius - 0.033) < TOL_LEN
    assert abs(p.height - 0.12) < 3e-3
    np.testing.assert_allclose(p.center, [0.0, 0.1, 0.2], atol=2e-3)
    assert np.linalg.norm(p.axis) == pytest.approx(1.0)
    assert p.axis[2] > 0  # canonical sign


def test_cylinder_frame_is_right_handed():
    p = fit_cylinder(cylinder_points())
    np.testing.assert_allclose(p.frame.T @ p.frame, np.eye(3), atol=1e-9)
    assert np.linalg.det(p.frame) == pytest.approx(1.0)
    np.testing.assert_allclose(p.frame[:, 2], p.axis, atol=1e-12)


@pytest.mark.parametrize("arc_deg", [120, 180])
def test_cylinder_partial_arc(arc_deg):
    p = fit_cylinder(cylinder_points(n=800, arc=np.radians(arc_deg)))
    assert abs(p.radius - 0.033) < 1.5e-3
    assert _angle_deg(p.axis, [0.3, 0.2, 0.9]) < 2.0


def test_cylinder_short_and_wide():
    # h < 2.45 r: the axis is the direction of *least* variance
    p = fit_cylinder(cylinder_points(radius=0.06, height=0.04, axis=(0, 0, 1)))
    assert _angle_deg(p.axis, [0, 0, 1]) < TOL_DEG
    assert abs(p.radius - 0.06) < TOL_LEN


def test_cylinder_standard_errors_match_monte_carlo():
    radii, axes, se_r, se_ax = [], [], [], []
    for seed in range(25):
        p = fit_cylinder(cylinder_points(n=300, seed=seed), solver="scipy")
        radii.append(p.radius)
        axes.append(_angle_deg(p.axis, [0.3, 0.2, 0.9]))
        se_r.append(p.std_errors["radius"])
        se_ax.append(p.std_errors["axis_deg"])
    assert np.std(radii) == pytest.approx(np.mean(se_r), rel=0.4)
    # the axis error is 2-D: its RMS over trials is the reported (root-sum-square) error
    assert np.sqrt(np.mean(np.square(axes))) == pytest.approx(np.mean(se_ax), rel=0.4)


def test_cylinder_fast_solver_agrees():
    x = cylinder_points()
    a, b = fit_cylinder(x), fit_cylinder(x, solver="fast")
    assert abs(a.radius - b.radius) < 1e-5
    assert _angle_deg(a.axis, b.axis) < 0.01
    assert np.isnan(b.std_errors["radius"])  # fast trial fits leave them out


def test_cylinder_axis_hint_and_gate():
    x = cylinder_points()
    assert fit_cylinder(x, axis0=[0.3, 0.2, 0.9], n_starts=1).radius == pytest.approx(
        0.033, abs=1e-3
    )
    assert fit_cylinder(sphere_points(), gate=1e-4, solver="fast") is None


# ------------------------------------------------------------------ plane
def test_plane_known_answer():
    x = slab_points(thickness=0.0)
    p = fit_plane(x)
    assert _angle_deg(p.normal, [0, 0, 1]) < 0.2
    np.testing.assert_allclose(p.extent, [0.3, 0.2], atol=3e-3)
    np.testing.assert_allclose(p.center, 0.0, atol=2e-3)
    assert p.thickness == 0.0
    assert p.normal[2] > 0


def test_plane_two_faces_give_the_mid_surface():
    x = slab_points(thickness=0.015, rim=150)
    one = fit_plane(x)
    two = fit_plane(x, two_sided=True)
    auto = fit_plane(x, two_sided="auto")
    assert one.rms > 5e-3
    assert two.thickness == pytest.approx(0.015, abs=5e-4)
    assert abs(two.center[2]) < 5e-4
    assert two.rms < 2 * NOISE  # the rim does not spoil the faces' fit
    assert auto.thickness == pytest.approx(two.thickness)
    # one face only: "auto" keeps one face
    assert fit_plane(slab_points(thickness=0.0), two_sided="auto").thickness == 0.0


def test_plane_curved_strip_is_not_a_slab():
    # a strip of a cylinder (middle and edges at different depths) is no two-faced board
    x = cylinder_points(n=800, radius=0.037, arc=np.radians(50), axis=(0, 0, 1))
    assert fit_plane(x, two_sided="auto").thickness == 0.0


def test_plane_extent_follows_the_rectangle_edges():
    # an uneven trace: a dense diagonal stroke tilts the principal axes, not the extent
    rng = np.random.default_rng(3)
    x = slab_points(thickness=0.0, n=300)
    t = rng.uniform(-0.5, 0.5, 700)
    stroke = np.column_stack([0.28 * t, 0.18 * t, np.zeros_like(t)])
    x = np.vstack([x, stroke + rng.normal(scale=NOISE, size=stroke.shape)])
    p = fit_plane(x)
    assert _angle_deg(p.frame[:, 0], [1, 0, 0]) < 1.5  # principal axes: 28 degrees off
    # the extent leaves out the extreme 0.25 % on each side (stray points): a little short
    # of the range of a sparse uniform sample, never longer
    span = np.ptp(x[:, :2], axis=0)
    assert np.all(np.asarray(p.extent) <= span + 1e-9)
    np.testing.assert_allclose(p.extent, span, atol=8e-3)


def test_plane_extent_ignores_a_stray_point():
    x = slab_points(thickness=0.0, n=2000)
    stray = np.array([[0.14, -0.115, 0.0], [-0.16, 0.06, 0.0]])  # 15 mm beyond the edges
    p = fit_plane(np.vstack([x, stray]))
    assert _angle_deg(p.frame[:, 0], [1, 0, 0]) < 0.5
    np.testing.assert_allclose(p.extent, [0.3, 0.2], atol=3e-3)


def test_plane_pcl_sac_plane_test():
    # PCL's plane-model test: a/d = -0.8964, b/d = -0.5868, c/d = -1.208 (tolerance 0.1)
    from pointshape.cloud import points_of
    from pointshape.io.clouds import read_cloud

    pts = points_of(read_cloud(DATASETS / "pcl" / "sac_plane_test.pcd"))
    p = fit_plane(pts, loss="cauchy", f_scale=0.01)
    dist = -float(p.normal @ p.center)
    np.testing.assert_allclose(p.normal / dist, [-0.8964, -0.5868, -1.208], atol=0.1)


# ------------------------------------------------------------------ residuals & dispatch
def test_residuals_of_bounded_surfaces():
    p = fit_cylinder(cylinder_points(axis=(0, 0, 1), center=(0, 0, 0), noise=1e-6))
    far_end = np.array([[0.033, 0.0, 0.06 + 0.01]])  # 1 cm beyond the end, on the radius
    assert p.residuals(far_end)[0] == pytest.approx(0.01, abs=2e-4)
    assert abs(p.residuals(far_end, bounded=False)[0]) < 2e-4
    b = fit_plane(slab_points(thickness=0.015, noise=1e-6, rim=100), two_sided=True)
    rim_point = b.center + b.frame @ np.array([0.0, b.extent[1] / 2, 0.0])
    assert abs(b.residuals(rim_point[None])[0]) < 1e-4  # on the box's side face


def test_fit_primitive_dispatch():
    assert fit_primitive(sphere_points(), "sphere").type == "sphere"
    with pytest.raises(InputError, match="unknown primitive 'cone'"):
        fit_primitive(sphere_points(), "cone")


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("fit,n", [(fit_sphere, 4), (fit_cylinder, 6), (fit_plane, 3)])
def test_too_few_points(fit, n):
    with pytest.raises(InputError, match=f"Expected at least {n} points"):
        fit(np.random.default_rng(0).normal(size=(n - 1, 3)))


@pytest.mark.parametrize("fit", [fit_sphere, fit_cylinder, fit_plane])
def test_nan_identical_collinear(fit):
    x = sphere_points(n=50)
    x[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit(x)
    with pytest.raises(InputError, match="identical"):
        fit(np.ones((20, 3)))
    line = np.outer(np.linspace(0, 1, 20), [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="collinear"):
        fit(line)


@pytest.mark.parametrize("fit", [fit_sphere, fit_cylinder])
def test_coplanar_points_do_not_define_a_sphere_or_cylinder(fit):
    x = slab_points(thickness=0.0, noise=0.0)
    with pytest.raises(InputError, match="coplanar"):
        fit(x)


def test_bad_options():
    x = sphere_points(n=50)
    with pytest.raises(InputError, match="loss must be one of"):
        fit_sphere(x, loss="l2")
    with pytest.raises(InputError, match="f_scale"):
        fit_sphere(x, loss="huber", f_scale=-1.0)
    with pytest.raises(InputError, match="solver='fast' supports only"):
        fit_sphere(x, loss="huber", solver="fast")
    with pytest.raises(InputError, match="two_sided"):
        fit_plane(x, two_sided="yes")
    with pytest.raises(InputError, match="axis0"):
        fit_cylinder(cylinder_points(), axis0=[0, 0, 0])
    with pytest.raises(InputError, match="shape \\(n_points, 3\\)"):
        fit_plane(np.zeros((10, 2)))


# -- one robust scale and one BIC for segmentation/ and primitives/ (issue 9) ----------------


def test_robust_scale_is_scipys_normal_mad():
    from scipy.stats import median_abs_deviation

    from pointshape.primitives.fitting import robust_scale

    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 300, 301):
        r = 0.002 + rng.standard_t(3, size=n) * 1e-3
        assert robust_scale(r) == pytest.approx(
            median_abs_deviation(r, scale="normal", center=lambda x, axis=None: 0.0), rel=1e-12
        )
        assert robust_scale(r, center="median") == pytest.approx(
            median_abs_deviation(r, scale="normal"), rel=1e-12
        )
    assert robust_scale([]) == float("inf")
    with pytest.raises(InputError, match="center"):
        robust_scale([1.0], center="mean")


def test_bic_formula_and_floor():
    from pointshape.primitives.fitting import bic

    assert bic(100, 0.01, 5, 1e-4) == pytest.approx(100 * np.log(1e-4) + 5 * np.log(100))
    assert bic(100, 1e-9, 5, 1e-3) == pytest.approx(100 * np.log(1e-6) + 5 * np.log(100))


def test_cone_fit_tells_a_frustum_from_a_cylinder():
    from pointshape.primitives.fitting import fit_cone

    rng = np.random.default_rng(4)
    t = rng.uniform(0, 0.04, 400)
    th = rng.uniform(0, 2 * np.pi, 400)
    r = 0.037 - 0.55 * t  # half-angle atan(0.55) = 28.8 deg
    pts = np.column_stack([r * np.cos(th), r * np.sin(th), t]) + rng.normal(0, 2e-4, (400, 3))
    cyl = fit_cylinder(pts)
    scale, half = fit_cone(pts, cyl)
    assert abs(abs(half) - np.degrees(np.arctan(0.55))) < 1.0
    assert scale < 4e-4 < robust_scale_of(cyl, pts)


def robust_scale_of(prim, pts):
    from pointshape.primitives.fitting import robust_scale

    return robust_scale(prim.residuals(pts))
