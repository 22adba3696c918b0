"""Tests of the white-tape marker detection and the stereo triangulation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pointshape.calibration.marker import (
    MarkerCandidate,
    detect_marker,
    find_marker_candidates,
    locate_marker,
    project_points,
    read_gray,
    triangulate_points,
)
from pointshape.calibration.rig import StereoRig
from pointshape.errors import DataFormatError, InputError
from pointshape.io.rig import read_rig_json, write_rig_json
from pointshape.rig import as_rig
from pointshape.sim.marker_session import (
    draw_disc,
    random_workspace_points,
    render_marker_pair,
    synthetic_rig,
)

# Tolerances in one place.
CENTROID_PX = 0.05  # sub-pixel centre of a drawn disc in noise (measured: ~0.007 mean)
EXACT_M = 1e-9  # triangulation of exact projections
MARKER_M = 1e-3  # triangulated marker centre from detected pixels


def _disc_image(uv, radius=6.0, size=(480, 640), noise=0.01, seed=0, level=0.95):
    rng = np.random.default_rng(seed)
    img = draw_disc(np.full(size, 0.05, np.float32), uv, radius, level)
    img += rng.normal(0, noise, size).astype(np.float32)
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)


@pytest.fixture
def distorted_rig() -> StereoRig:
    K_l = np.array([[810.0, 0, 322.0], [0, 805.0, 241.0], [0, 0, 1]])
    K_r = np.array([[790.0, 0, 318.0], [0, 792.0, 236.0], [0, 0, 1]])
    rig = StereoRig(
        image_size=(640, 480),
        K_left=K_l,
        dist_left=[-0.2, 0.1, 0.001, -0.001, 0.0],
        K_right=K_r,
        dist_right=[-0.15, 0.05, 0.0, 0.002, 0.0],
        R=np.eye(3),
        T=[-0.1, 0.002, 0.001],
    )
    return rig.with_vergence(6.0)


def test_smoke():
    uv = detect_marker(_disc_image((300.3, 200.7)))
    assert uv == pytest.approx([300.3, 200.7], abs=CENTROID_PX)


def test_shapes(distorted_rig):
    assert detect_marker(_disc_image((100.0, 100.0))).shape == (2,)
    pts = random_workspace_points(7, 0)
    assert project_points(pts, distorted_rig, "left").shape == (7, 2)
    uvl = project_points(pts, distorted_rig, "left")
    uvr = project_points(pts, distorted_rig, "right")
    assert triangulate_points(uvl, uvr, distorted_rig).shape == (7, 3)
    assert triangulate_points(uvl[0], uvr[0], distorted_rig).shape == (1, 3)
    cands = find_marker_candidates(_disc_image((100.0, 100.0)))
    assert len(cands) == 1 and isinstance(cands[0], MarkerCandidate)


@pytest.mark.parametrize("seed", range(10))
def test_subpixel_centroid(seed):
    rng = np.random.default_rng(seed)
    uv = rng.uniform([50, 50], [590, 430])
    radius = rng.uniform(3.0, 12.0)
    found = detect_marker(_disc_image(uv, radius, seed=seed))
    assert np.linalg.norm(found - uv) < CENTROID_PX


def test_centroid_on_colour_and_16_bit_images():
    img8 = _disc_image((200.25, 150.75))
    bgr = cv2.cvtColor(img8, cv2.COLOR_GRAY2BGR)
    assert detect_marker(bgr) == pytest.approx([200.25, 150.75], abs=CENTROID_PX)
    img16 = img8.astype(np.uint16) * 257
    assert detect_marker(img16) == pytest.approx([200.25, 150.75], abs=CENTROID_PX)
    assert detect_marker(img8.astype(np.float32) / 255) == pytest.approx(
        [200.25, 150.75], abs=CENTROID_PX
    )


def test_white_tape_among_bright_colours():
    # a saturated orange patch is as bright as the tape in luminance but not white
    grey = _disc_image((300.0, 200.0), radius=7)
    bgr = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    cv2.circle(bgr, (100, 400), 9, (30, 200, 255), -1)
    assert detect_marker(bgr) == pytest.approx([300, 200], abs=CENTROID_PX)
    with pytest.raises(InputError, match="ambiguous"):
        detect_marker(bgr, brightness="gray")
    with pytest.raises(InputError, match="brightness"):
        detect_marker(bgr, brightness="red")


def test_detect_from_file(tmp_path):
    path = tmp_path / "m.png"
    cv2.imwrite(str(path), _disc_image((321.5, 99.25)))
    assert detect_marker(path) == pytest.approx([321.5, 99.25], abs=CENTROID_PX)


def test_dark_sensor_body_is_not_a_marker():
    # the sensor body is a little brighter than the background; only the tape counts
    img = np.full((480, 640), 0.05, np.float32)
    cv2.rectangle(img, (250, 180), (350, 300), 0.2, -1)
    cv2.circle(img, (300, 240), 8, 0.95, -1, cv2.LINE_AA)
    uv = detect_marker((img * 255).astype(np.uint8))
    assert uv == pytest.approx([300, 240], abs=CENTROID_PX)


def test_elongated_and_ragged_blobs_are_rejected():
    img = np.full((480, 640), 10, np.uint8)
    cv2.line(img, (100, 100), (300, 120), 250, 3)  # a long bright strip (cable, edge)
    with pytest.raises(InputError, match=r"rejected.*aspect"):
        detect_marker(img, name="left image")
    cv2.circle(img, (400, 300), 7, 250, -1)
    assert detect_marker(img) == pytest.approx([400, 300], abs=CENTROID_PX)
    ring = np.full((480, 640), 10, np.uint8)
    cv2.circle(ring, (300, 200), 30, 250, 2)  # a hollow ring
    with pytest.raises(InputError, match="fill"):
        detect_marker(ring)


def test_size_filters():
    img = _disc_image((300.0, 200.0), radius=1.0)
    with pytest.raises(InputError, match="min_area"):
        detect_marker(img)
    assert detect_marker(img, min_area=1) == pytest.approx([300, 200], abs=0.3)
    big = _disc_image((300.0, 200.0), radius=40.0)
    with pytest.raises(InputError, match="max_area"):
        detect_marker(big, max_area=1000)


# --- bad input -------------------------------------------------------------------------


def test_missing_image(tmp_path):
    with pytest.raises(DataFormatError, match="not found") as info:
        detect_marker(tmp_path / "nope.png")
    assert "nope.png" in str(info.value)


def test_unreadable_image(tmp_path):
    path = tmp_path / "bad.png"
    path.write_bytes(b"this is not a png")
    with pytest.raises(DataFormatError, match="bad.png"):
        detect_marker(path)


def test_no_marker_names_the_image():
    dark = np.full((480, 640), 12, np.uint8)
    with pytest.raises(InputError, match=r"right image: no marker found.*brightest spot"):
        detect_marker(dark, name="right image")


def test_ambiguous_marker():
    img = _disc_image((100.0, 100.0), radius=6)
    img = np.maximum(img, _disc_image((400.0, 300.0), radius=8, seed=1))
    with pytest.raises(InputError, match="ambiguous marker: 2 candidates"):
        detect_marker(img, name="left image")
    assert detect_marker(img, select="largest") == pytest.approx([400, 300], abs=CENTROID_PX)
    with pytest.raises(InputError, match="select"):
        detect_marker(img, select="first")


def test_bad_arrays():
    with pytest.raises(InputError, match="shape"):
        read_gray(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(InputError, match="dtype"):
        read_gray(np.zeros((4, 4), np.int64))
    with pytest.raises(InputError, match="NaN"):
        read_gray(np.full((4, 4), np.nan, np.float32))


def test_left_right_size_mismatch():
    rig = synthetic_rig()
    with pytest.raises(InputError, match="differ in size"):
        locate_marker(_disc_image((100, 100)), _disc_image((100, 100), size=(240, 320)), rig)


def test_image_size_differs_from_rig():
    rig = synthetic_rig(image_size=(320, 240), focal_px=400)
    with pytest.raises(InputError, match="image_size"):
        locate_marker(_disc_image((100, 100)), _disc_image((100, 100)), rig)


def test_rig_errors(tmp_path):
    with pytest.raises(InputError, match="missing 'K_left'"):
        as_rig({"K_right": np.eye(3), "R": np.eye(3), "T": [1, 0, 0]})
    with pytest.raises(InputError, match=r"'R' has shape"):
        as_rig({"K_left": np.eye(3), "K_right": np.eye(3), "R": np.eye(2), "T": [1, 0, 0]})
    with pytest.raises(DataFormatError, match="not found"):
        read_rig_json(tmp_path / "rig.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "K_left": [1, 2,\n')
    with pytest.raises(DataFormatError, match="bad.json:3"):
        read_rig_json(bad)


def test_read_rig_json_round_trip(tmp_path, distorted_rig):
    write_rig_json(distorted_rig, tmp_path / "rig.json")
    data = read_rig_json(tmp_path / "rig.json")
    np.testing.assert_allclose(data.K_left, distorted_rig.K_left)
    np.testing.assert_allclose(as_rig(data).T, distorted_rig.T)


# --- triangulation ---------------------------------------------------------------------


def test_triangulation_exact_with_distortion(distorted_rig):
    pts = random_workspace_points(50, 3)
    uvl = project_points(pts, distorted_rig, "left")
    uvr = project_points(pts, distorted_rig, "right")
    np.testing.assert_allclose(triangulate_points(uvl, uvr, distorted_rig), pts, atol=EXACT_M)


def test_triangulation_of_rectified_pixels(distorted_rig):
    pts = random_workspace_points(20, 4)
    rect = distorted_rig.rectification
    uvl = cv2.undistortPoints(
        project_points(pts, distorted_rig, "left").reshape(-1, 1, 2),
        distorted_rig.K_left,
        distorted_rig.dist_left,
        R=rect.R1,
        P=rect.P1,
    ).reshape(-1, 2)
    uvr = cv2.undistortPoints(
        project_points(pts, distorted_rig, "right").reshape(-1, 1, 2),
        distorted_rig.K_right,
        distorted_rig.dist_right,
        R=rect.R2,
        P=rect.P2,
    ).reshape(-1, 2)
    np.testing.assert_allclose(uvl[:, 1], uvr[:, 1], atol=1e-6)  # really rectified
    got = triangulate_points(uvl, uvr, distorted_rig, rectification=rect)
    np.testing.assert_allclose(got, pts, atol=1e-6)
    got_tuple = triangulate_points(uvl, uvr, distorted_rig, (rect.R1, rect.R2, rect.P1, rect.P2))
    np.testing.assert_allclose(got_tuple, got)


def test_triangulation_behind_camera():
    rig = synthetic_rig()
    # swapped left/right pixels of a near point give a point behind the cameras
    p = np.array([[0.0, 0.0, 0.3]])
    uvl, uvr = project_points(p, rig, "left"), project_points(p, rig, "right")
    with pytest.raises(InputError, match="behind a camera"):
        triangulate_points(uvr, uvl, rig)


def test_triangulation_bad_input():
    rig = synthetic_rig()
    with pytest.raises(InputError, match="shape"):
        triangulate_points(np.zeros((3, 3)), np.zeros((3, 3)), rig)
    with pytest.raises(InputError, match="NaN"):
        triangulate_points([np.nan, 1.0], [1.0, 1.0], rig)
    with pytest.raises(InputError, match="uv_right has shape"):
        triangulate_points(np.zeros((3, 2)), np.zeros((2, 2)), rig)


@pytest.mark.parametrize("seed", range(5))
def test_locate_marker_in_rendered_pair(seed):
    rig = synthetic_rig(vergence_deg=5.0)
    p = random_workspace_points(1, seed)[0]
    left, right = render_marker_pair(p, rig, rng=np.random.default_rng(seed))
    obs = locate_marker(left, right, rig)
    assert np.linalg.norm(obs.point - p) < MARKER_M
    assert obs.reprojection_px.shape == (2,) and obs.reprojection_px.max() < 0.2
    np.testing.assert_allclose(
        obs.uv_left, project_points(p[None], rig, "left")[0], atol=CENTROID_PX
    )


def test_locate_marker_names_the_failing_image(tmp_path):
    rig = synthetic_rig()
    left, _ = render_marker_pair([0.0, 0.0, 0.6], rig)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), np.full_like(left, 10))
    with pytest.raises(InputError, match=r"right image .*r\.png: no marker found"):
        locate_marker(tmp_path / "l.png", tmp_path / "r.png", rig)
