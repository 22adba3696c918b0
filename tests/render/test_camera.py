import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.render import (
    VIEW_NAMES,
    frame_view,
    intrinsics_from_fov,
    look_at,
    robust_bounds,
    support_axes,
)

RNG = np.random.default_rng(0)
BOTTLE = np.c_[RNG.normal(0, 0.037, (500, 2)), RNG.uniform(0, 0.30, 500)]


def test_look_at_maps_eye_to_origin_and_center_ahead():
    E = look_at([1.0, -1.0, 1.0], [0.0, 0.0, 0.0], [0, 0, 1])
    assert E.shape == (4, 4)
    np.testing.assert_allclose(E[:3, :3] @ E[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(E[:3, :3]), 1.0)
    np.testing.assert_allclose(E[:3, :3] @ [1, -1, 1] + E[:3, 3], 0, atol=1e-12)
    c = E[:3, 3]  # the centre (origin) in camera coordinates
    np.testing.assert_allclose(c, [0, 0, np.sqrt(3)], atol=1e-12)
    up_cam = E[:3, :3] @ [0, 0, 1]
    assert up_cam[1] < 0  # world up is image up (camera -y)


def test_look_at_bad_input():
    with pytest.raises(InputError, match="coincide"):
        look_at([0, 0, 1], [0, 0, 1])
    with pytest.raises(InputError, match="parallel"):
        look_at([0, 0, 1], [0, 0, 0], [0, 0, 1])
    with pytest.raises(InputError, match="3 finite"):
        look_at([0, 0], [0, 0, 0])


def test_intrinsics_from_fov():
    K = intrinsics_from_fov(640, 480, 90.0)
    np.testing.assert_allclose(K, [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]])
    with pytest.raises(InputError):
        intrinsics_from_fov(640, 480, 0.0)
    with pytest.raises(InputError):
        intrinsics_from_fov(0, 480)


def test_robust_bounds_ignores_far_outliers():
    pts = np.vstack([BOTTLE, [[5.0, 5.0, 5.0]]])
    lo, hi = robust_bounds(pts, trim=0.01)
    assert hi.max() < 0.31
    lo0, hi0 = robust_bounds(pts, trim=0.0)
    np.testing.assert_allclose(hi0, [5, 5, 5])
    with pytest.raises(InputError):
        robust_bounds(pts, trim=0.6)
    with pytest.raises(InputError):
        robust_bounds(np.zeros((0, 3)))


@pytest.mark.parametrize("view", VIEW_NAMES)
def test_frame_view_fits_and_fills(view):
    cam = frame_view(BOTTLE, view, 1280, 960, fill=0.85, trim=0.0)
    lo, hi = BOTTLE.min(0), BOTTLE.max(0)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    uv = cam.project(corners)
    # every corner inside the frame, and the box touches the 85 % fill on one axis
    rel = np.abs(uv - [cam.K[0, 2], cam.K[1, 2]]) / [640.0, 480.0]
    assert rel.max() == pytest.approx(0.85, abs=1e-6)
    assert np.all(rel <= 0.85 + 1e-6)
    centre = cam.project(((lo + hi) / 2)[None])[0]
    np.testing.assert_allclose(centre, [639.5, 479.5], atol=1e-6)
    assert 0 < cam.near < cam.far


def test_frame_view_bad_view():
    with pytest.raises(InputError, match="unknown view 'side'"):
        frame_view(BOTTLE, "side")


def test_support_axes_of_a_scan_in_a_y_down_camera_frame():
    """PCL's scans: camera at the origin, y down, z forward, a table below and ahead. Up is
    the table normal turned toward the camera (-y), forward level and away from the camera."""
    normal = np.array([-0.0162, 0.8377, 0.5459])  # PCL's table plane normal, pointing down
    A = support_axes(normal, [0.0, 0.3, 1.0], [0.0, 0.25, 1.0])
    np.testing.assert_allclose(A @ A.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(A) == pytest.approx(1.0)
    np.testing.assert_allclose(A[2], -normal / np.linalg.norm(normal), atol=1e-12)
    assert A[1] @ [0, 0, 1] > 0.5 and abs(A[1] @ A[2]) < 1e-12


def test_frame_view_with_axes_puts_up_up_and_front_on_the_sensor_side():
    normal = np.array([0.0, 1.0, 0.0])  # a floor under a y-down camera
    pts = np.c_[RNG.uniform(-0.2, 0.2, 300), np.full(300, 0.4), RNG.uniform(0.8, 1.2, 300)]
    A = support_axes(normal, [0, 0.4, 1.0], pts.mean(0))
    front = frame_view(pts, "front", 320, 240, axes=A)
    eye = -front.world2camera[:3, :3].T @ front.world2camera[:3, 3]
    assert eye[2] < pts[:, 2].min()  # looking from the camera's side (z < the scene)
    # a point above the floor (toward -y) appears above the centre in the image (smaller v)
    c = pts.mean(0)
    v_above = front.project((c + [0, -0.1, 0])[None])[0, 1]
    assert v_above < front.project(c[None])[0, 1]
    with pytest.raises(InputError, match="axes must be a 3 x 3 rotation"):
        frame_view(pts, "front", axes=np.ones((3, 3)))
