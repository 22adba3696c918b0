"""Offscreen renders: size, determinism, where the object lands, pinhole depth and projection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pointshape import render
from pointshape.errors import InputError
from pointshape.render import RenderWorker, render_pinhole, render_pinhole_views, render_scene

#: Depths must match the analytic camera this well.
DEPTH_TOL = 1e-4  # metres, at 1-2 m

RNG = np.random.default_rng(1)
#: Half width of the squares of the projection test, pixels (edges away from pixel centres).
HALF_PX = 5.2


def _inside(c):
    """Pixel indices whose centres lie within HALF_PX of the coordinate c."""
    return np.arange(np.ceil(c - HALF_PX), np.floor(c + HALF_PX) + 1)


def _bottle_trace(n=1500):
    th = RNG.uniform(0, 2 * np.pi, n)
    z = RNG.uniform(0, 0.30, n)
    r = np.where(z < 0.21, 0.037, 0.015)
    pts = np.c_[r * np.cos(th), r * np.sin(th), z]
    station = np.where(th < np.pi, 1, 2)
    return pts, station


def _quad(center, half, color):
    """A camera-facing square (both windings) in the z = const plane, as a mesh spec."""
    x, y, z = center
    v = np.array(
        [
            [x - half, y - half, z],
            [x + half, y - half, z],
            [x + half, y + half, z],
            [x - half, y + half, z],
        ]
    )
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])
    return {"vertices": v, "triangles": t, "color": color, "shading": "unlit"}


def test_render_scene_png_size_and_trace_visible(renderer, tmp_path):
    pts, st = _bottle_trace()
    out = tmp_path / "trace.png"
    img = render_scene(
        out, clouds=[{"points": pts, "colors": render.colors_by_station(st), "point_size": 4}]
    )
    assert img.shape == (960, 1280, 3) and img.dtype == np.uint8
    back = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert back.shape == (960, 1280, 3)
    np.testing.assert_array_equal(back[..., ::-1], img)
    # white background in the corners, both finger colours present
    assert np.all(img[:20, :20] == 255) and np.all(img[-20:, -20:] == 255)
    red = (img[..., 0] > 150) & (img[..., 2] < 90)
    blue = (img[..., 2] > 150) & (img[..., 0] < 90)
    assert red.sum() > 2000 and blue.sum() > 2000
    # the object fills most of the frame's height (fill 0.85 of the limiting axis)
    rows = np.flatnonzero((img < 250).any(axis=(1, 2)))
    assert (rows[-1] - rows[0]) / 960 > 0.7


def test_render_is_deterministic_across_workers(renderer, tmp_path):
    pts, st = _bottle_trace()
    cyl = _quad((0, 0, 0.1), 0.03, (0.2, 0.6, 0.2))
    cyl["shading"] = "lit"
    cyl["opacity"] = 0.4
    scene = {
        "clouds": [{"points": pts, "colors": render.colors_by_station(st)}],
        "meshes": [cyl],
        "width": 320,
        "height": 240,
        "view": "iso",
    }
    a = render_scene(tmp_path / "a.png", **scene)
    with RenderWorker() as fresh:
        b = render_scene(tmp_path / "b.png", worker=fresh, **scene)
    np.testing.assert_array_equal(a, b)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_render_scenes_batch_one_worker(renderer, tmp_path):
    pts, st = _bottle_trace(300)
    cloud = {"points": pts, "colors": render.colors_by_station(st)}
    imgs = render.render_scenes(
        [
            {
                "path_png": tmp_path / f"{v}.png",
                "clouds": [cloud],
                "view": v,
                "width": 160,
                "height": 120,
            }
            for v in render.VIEW_NAMES
        ]
    )
    assert [i.shape for i in imgs] == [(120, 160, 3)] * 3
    assert all((tmp_path / f"{v}.png").exists() for v in render.VIEW_NAMES)
    assert not np.array_equal(imgs[0], imgs[2])  # iso and top differ


def test_colors_reach_the_image_exactly(renderer):
    """Unlit colours and the background come out as given (no tone mapping, no gamma)."""
    K = np.array([[200.0, 0, 79.5], [0, 200.0, 59.5], [0, 0, 1]])
    meshes = [_quad((-0.3, 0, 1.0), 0.1, (0.8, 0.4, 0.2)), _quad((0.3, 0, 1.0), 0.1, (0.25,) * 3)]
    rgb, _ = render_pinhole(K, 160, 120, np.eye(4), {"meshes": meshes}, background=(0, 0, 0.5))
    np.testing.assert_array_equal(rgb[60, 20], [204, 102, 51])
    np.testing.assert_array_equal(rgb[60, 140], [64, 64, 64])
    np.testing.assert_array_equal(rgb[5, 80], [0, 0, 128])


def test_pinhole_projection_and_depth_match_the_camera(renderer):
    """Squares centred on known 3-D points land where K [R | t] puts them; depth is camera z."""
    K = np.array([[800.0, 0, 311.3], [0, 800.0, 247.6], [0, 0, 1]])
    targets = [(100.0, 100.0, 1.0), (500.3, 400.7, 1.3), (320.0, 240.0, 1.6), (50.5, 420.25, 1.9)]
    # a camera 1 m behind the world origin, turned a little: world2camera = [R | t]
    from scipy.spatial.transform import Rotation

    E = np.eye(4)
    E[:3, :3] = Rotation.from_euler("xyz", [4, -7, 3], degrees=True).as_matrix()
    E[:3, 3] = [0.05, -0.02, 0.3]
    cam2world = np.linalg.inv(E)
    meshes, centres = [], []
    for u, v, z in targets:
        half = HALF_PX * z / K[0, 0]
        c_cam = np.array([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])
        sq = _quad(c_cam, half, (1.0, 1.0, 1.0))
        sq["vertices"] = sq["vertices"] @ cam2world[:3, :3].T + cam2world[:3, 3]
        meshes.append(sq)
        centres.append(c_cam @ cam2world[:3, :3].T + cam2world[:3, 3])
    rgb, depth = render_pinhole(K, 640, 480, E, {"meshes": meshes}, background=(0, 0, 0))
    assert rgb.shape == (480, 640, 3) and depth.shape == (480, 640) and depth.dtype == np.float32
    expect = render.PinholeCamera(K, E, 640, 480).project(np.array(centres))
    for (u, v, z), (eu, ev) in zip(targets, expect, strict=True):
        assert (eu, ev) == pytest.approx((u, v), abs=1e-9)
        # a pixel (i, j) is lit iff its centre lies inside the square (OpenCV: centre at i, j);
        # a half-pixel error in the convention would shift every edge and fail this
        lit = rgb[..., 0] > 128
        cols = np.flatnonzero(lit[int(round(v))])
        rows = np.flatnonzero(lit[:, int(round(u))])
        np.testing.assert_array_equal(cols, _inside(u))
        np.testing.assert_array_equal(rows, _inside(v))
        assert depth[int(round(v)), int(round(u))] == pytest.approx(z, abs=DEPTH_TOL)
    assert np.isinf(depth[0, 320])  # nothing there


def test_pinhole_depth_of_a_tilted_plane(renderer):
    """Depth of the plane z = 1.5 + 0.2 x (camera frame) against the analytic ray hit."""
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    x = np.linspace(-2, 2, 9)
    X, Y = np.meshgrid(x, x)
    V = np.c_[X.ravel(), Y.ravel(), 1.5 + 0.2 * X.ravel()]
    tri = []
    for i in range(8):
        for j in range(8):
            a = i * 9 + j
            tri += [[a, a + 1, a + 10], [a, a + 10, a + 9]]
    tri = np.array(tri)
    mesh = {
        "vertices": V,
        "triangles": np.vstack([tri, tri[:, ::-1]]),
        "color": (0.5, 0.5, 0.5),
        "shading": "unlit",
    }
    _, depth = render_pinhole(K, 320, 240, np.eye(4), {"meshes": [mesh]}, near=0.1, far=10)
    u, v = np.meshgrid(np.arange(320), np.arange(240))
    # ray (x/z, y/z) = ((u - cx)/fx, ...): z = 1.5 + 0.2 z (u - cx)/fx -> z = 1.5 / (1 - 0.2 a)
    a = (u - K[0, 2]) / K[0, 0]
    np.testing.assert_allclose(depth, 1.5 / (1 - 0.2 * a), atol=DEPTH_TOL)


def test_pinhole_views_share_one_upload(renderer):
    K = np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])
    cams = [
        render.PinholeCamera(K, render.look_at([x, -1, 0], [x, 0, 0], [0, 0, 1]), 64, 48)
        for x in (0.0, 0.1)
    ]
    sq = _quad((0, 0, 0), 0.05, (1, 0, 0))
    sq["vertices"] = sq["vertices"][:, [0, 2, 1]]  # in the plane y = 0, facing the cameras
    views = render_pinhole_views(cams, meshes=[sq])
    assert len(views) == 2
    # the square is 1 m ahead: 10 cm to the right, the camera sees it 10 px further left
    cols = [
        np.flatnonzero(((rgb[..., 0] > 200) & (rgb[..., 1] < 60)).any(axis=0)) for rgb, _ in views
    ]
    assert cols[0].mean() - cols[1].mean() == pytest.approx(10.0, abs=0.6)
    assert views[0][1][24, 32] == pytest.approx(1.0, abs=1e-4)


def test_bad_scene_input(tmp_path):
    pts = np.zeros((3, 3))
    with pytest.raises(InputError, match="must end in .png"):
        render_scene(tmp_path / "x.jpg", clouds=[{"points": pts}])
    with pytest.raises(InputError, match="unknown key"):
        render_scene(None, clouds=[{"points": pts, "colour": (1, 0, 0)}])
    with pytest.raises(InputError, match="shape \\(3, 3\\)"):
        render_scene(None, clouds=[{"points": pts, "colors": np.zeros((2, 3))}])
    with pytest.raises(InputError, match="in \\[0, 1\\]"):
        render_scene(None, clouds=[{"points": pts, "colors": (255, 0, 0)}])
    with pytest.raises(InputError, match="nothing to render"):
        render_scene(None, clouds=[{"points": np.zeros((0, 3))}])
    with pytest.raises(InputError, match="NaN"):
        render_scene(None, clouds=[{"points": [[0, 0, np.nan]]}])
    with pytest.raises(InputError, match="triangles index"):
        render_scene(None, meshes=[{"vertices": pts, "triangles": [[0, 1, 5]]}])
    with pytest.raises(InputError, match="unknown view"):
        render_scene(None, clouds=[{"points": pts}], view="side")
    with pytest.raises(InputError, match="K of shape"):
        render_pinhole(np.eye(2), 64, 48, np.eye(4), {})
    with pytest.raises(InputError, match="near < far"):
        render_pinhole(np.eye(3), 64, 48, np.eye(4), {}, near=1.0, far=0.5)
    with pytest.raises(InputError, match="textures need shading 'unlit'"):
        render_scene(
            None,
            meshes=[
                {
                    "vertices": pts,
                    "triangles": [[0, 1, 2]],
                    "texture": np.zeros((4, 4, 3), np.uint8),
                    "uvs": np.zeros((3, 2)),
                }
            ],
        )
