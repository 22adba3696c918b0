"""Disparity, depth, points and horopter segmentation; the disparity evaluation CLI."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from pointshape.calibration.rig import StereoRig
from pointshape.cli import main
from pointshape.cloud import n_points, points_of
from pointshape.errors import InputError
from pointshape.frames import transform_from
from pointshape.io.images import read_disparity, read_image, write_image
from pointshape.sources.stereo import (
    cloud_from_disparity,
    compute_disparity,
    depth_from_disparity,
    disparity_errors,
    fill_disparity_holes,
    horopter_disparity,
    horopter_mask,
    num_disparities_for,
    points_from_disparity,
    segment_image,
    stereobm_reference,
)

#: The task's aim for the default settings on the Middlebury pairs.
MAX_BAD1 = 0.15
F_PX, B_M = 500.0, 0.1


def rig_for(w: int, h: int, **kwargs) -> StereoRig:
    K = np.array([[F_PX, 0, (w - 1) / 2], [0, F_PX, (h - 1) / 2], [0, 0, 1.0]])
    return StereoRig((w, h), K, np.zeros(5), K, np.zeros(5), np.eye(3), [-B_M, 0, 0], **kwargs)


def texture(h: int, w: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.integers(0, 256, (h, w), dtype=np.uint8), (0, 0), 1.0)
    return cv2.equalizeHist(img)


@pytest.fixture(scope="module")
def layered_pair():
    """A background at 8 px and a foreground square at 20 px; exact ground truth."""
    h, w, d_bg, d_fg = 160, 240, 8, 20
    bg = texture(h, w + d_bg, 0)
    fg = texture(h, w, 1)
    y0, y1, x0, x1 = 50, 110, 100, 160
    left = bg[:, :w].copy()
    left[y0:y1, x0:x1] = fg[y0:y1, x0:x1]
    right = bg[:, d_bg : d_bg + w].copy()  # right(x) = left-scene(x + d)
    right[y0:y1, x0 - d_fg : x1 - d_fg] = fg[y0:y1, x0:x1]
    gt = np.full((h, w), float(d_bg), np.float32)
    gt[y0:y1, x0:x1] = d_fg
    gt[:, :d_bg] = np.nan  # no match inside the right image
    return left, right, gt


# --- disparity ------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["sgbm", "bm"])
def test_layered_pair_known_answer(layered_pair, method):
    left, right, gt = layered_pair
    d = compute_disparity(left, right, method, num_disparities=32)
    assert d.shape == left.shape and d.dtype == np.float32
    scores = disparity_errors(d, gt)
    assert scores["coverage"] == 1.0
    assert scores["bad1_all"] < 0.05, scores
    assert np.nanmedian(d[60:100, 110:150]) == pytest.approx(20, abs=0.25)
    assert np.nanmedian(d[:, 180:]) == pytest.approx(8, abs=0.25)


def test_post_processing_switches(layered_pair):
    left, right, gt = layered_pair
    raw = compute_disparity(
        left, right, num_disparities=32, fill_holes=False, median_size=0, full_width=False
    )
    assert np.isnan(raw[:, :32]).all()  # OpenCV leaves the first ndisp columns empty
    full = compute_disparity(left, right, num_disparities=32, fill_holes=False, median_size=0)
    assert np.isfinite(full[:, 8:32]).mean() > 0.8  # padding lets them be matched
    # the LR check marks the occluded strip left of the foreground
    occluded = raw[55:105, 88:100]
    assert np.isnan(occluded).mean() > 0.5
    filled = compute_disparity(left, right, num_disparities=32, median_size=0)
    # half-occlusions are filled from the background side
    assert np.nanmedian(filled[55:105, 88:100]) == pytest.approx(8, abs=0.5)


def test_fill_disparity_holes_known_answer():
    d = np.array(
        [[np.nan, 5, np.nan, np.nan, 9, np.nan], [np.nan] * 6, [1, np.nan, 3, 4, 5, 6]], np.float32
    )
    f = fill_disparity_holes(d)
    np.testing.assert_array_equal(f[0], [5, 5, 5, 5, 9, 9])  # smaller side: background
    np.testing.assert_array_equal(f[2], [1, 1, 3, 4, 5, 6])
    np.testing.assert_array_equal(f[1], [1, 1, 3, 4, 5, 6])  # empty row: from its columns
    limited = fill_disparity_holes(d, max_width=1)
    assert np.isnan(limited[0, 2]) and np.isnan(limited[0, 3]) and limited[0, 0] == 5
    with pytest.raises(InputError):
        fill_disparity_holes(np.zeros(3))


def test_compute_disparity_bad_input(layered_pair):
    left, right, _ = layered_pair
    with pytest.raises(InputError, match="differ"):
        compute_disparity(left, right[:, :-1])
    with pytest.raises(InputError, match="multiple of 16"):
        compute_disparity(left, right, num_disparities=50)
    with pytest.raises(InputError, match="odd"):
        compute_disparity(left, right, block_size=4)
    with pytest.raises(InputError, match="median_size"):
        compute_disparity(left, right, median_size=7)
    with pytest.raises(InputError, match="method"):
        compute_disparity(left, right, method="census")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="shape"):
        compute_disparity(np.zeros((4, 4, 2), np.uint8), np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(InputError, match="leaves no column"):
        compute_disparity(left, right, num_disparities=256, full_width=False)
    with pytest.raises(InputError, match="sgbm_paths must be 3, 5 or 8"):
        compute_disparity(left, right, sgbm_paths=4)


def test_disparity_errors_known_answer():
    gt = np.array([[10, 10, np.nan, 10], [10, np.inf, 10, 10]], np.float32)
    est = np.array([[10.5, 12, 3, np.nan], [11.5, 10, 7.5, 10]], np.float32)
    s = disparity_errors(est, gt)
    assert s["n_known"] == 6
    # errors on known pixels with an estimate: 0.5, 2, 1.5, 2.5, 0 ; one without estimate
    assert s["bad1_all"] == pytest.approx(4 / 6)
    assert s["bad2_all"] == pytest.approx(2 / 6)
    assert s["coverage"] == pytest.approx(5 / 6)
    assert s["mae"] == pytest.approx((0.5 + 2 + 1.5 + 2.5 + 0) / 5)
    with pytest.raises(InputError, match="shape"):
        disparity_errors(est, gt[:, :2])
    with pytest.raises(InputError, match="no known pixel"):
        disparity_errors(est, np.full_like(gt, np.nan))


def _middlebury_scores(left, right, gt):
    nd = int(math.ceil((np.nanmax(gt) + 1) / 16) * 16)
    ours = disparity_errors(compute_disparity(left, right, num_disparities=nd), gt)
    peer = disparity_errors(stereobm_reference(left, right, nd), gt)
    print(f"bad1_all ours {ours['bad1_all']:.4f} StereoBM(21) {peer['bad1_all']:.4f}")
    return ours, peer


def test_aloe_beats_stereobm(datasets):
    d = datasets / "opencv_samples"
    ours, peer = _middlebury_scores(
        read_image(d / "aloeL.jpg"), read_image(d / "aloeR.jpg"), read_disparity(d / "aloeGT.png")
    )
    assert ours["bad1_all"] < peer["bad1_all"]
    assert ours["bad1_all"] < MAX_BAD1  # measured 0.129 (StereoBM: 0.433)


def test_motorcycle_beats_stereobm():
    skdata = pytest.importorskip("skimage.data")
    left, right, gt = skdata.stereo_motorcycle()
    gt = np.where(np.isfinite(gt), gt, np.nan).astype(np.float32)
    ours, peer = _middlebury_scores(left[..., ::-1], right[..., ::-1], gt)
    assert ours["bad1_all"] < peer["bad1_all"]
    assert ours["bad1_all"] < MAX_BAD1  # measured 0.094 (StereoBM: 0.336)


def test_num_disparities_for():
    rig = rig_for(640, 480)
    assert num_disparities_for(rig, 1.0) == 64  # f B / Z = 50 px, + 1, up to 16s
    assert num_disparities_for(rig, 0.5) == 112  # 100 px
    assert num_disparities_for(rig, 100.0) == 16
    with pytest.raises(InputError, match="min_depth_m"):
        num_disparities_for(rig, 0.0)


# --- depth and points -----------------------------------------------------------------------


def test_depth_and_points_known_answer():
    rig = rig_for(64, 48)
    d = np.full((48, 64), 25.0, np.float32)
    d[0, 0] = np.nan
    d[0, 1] = 0.0  # at infinity
    z = depth_from_disparity(d, rig.Q)
    assert np.isnan(z[0, 0]) and np.isnan(z[0, 1])
    np.testing.assert_allclose(z[1:], F_PX * B_M / 25.0, rtol=1e-6)  # 2 m
    pts, pix = points_from_disparity(d, rig.Q)
    assert pts.shape == (48 * 64 - 2, 3) and pix.shape == (48 * 64 - 2, 2)
    np.testing.assert_allclose(pts[:, 2], 2.0, rtol=1e-6)
    u, v = pix[:, 1], pix[:, 0]
    np.testing.assert_allclose(pts[:, 0], (u - 31.5) * 2.0 / F_PX, atol=1e-6)
    np.testing.assert_allclose(pts[:, 1], (v - 23.5) * 2.0 / F_PX, atol=1e-6)
    mask = np.zeros((48, 64), bool)
    mask[10:20, 10:20] = True
    assert len(points_from_disparity(d, rig.Q, mask)[0]) == 100
    assert len(points_from_disparity(d, rig.Q, max_depth_m=1.5)[0]) == 0
    with pytest.raises(InputError, match="mask"):
        points_from_disparity(d, rig.Q, mask[:5])
    with pytest.raises(InputError, match="Q"):
        points_from_disparity(d, np.zeros((4, 4)))


def test_cloud_frames_and_colours():
    world = transform_from(np.eye(3), [1.0, 2.0, 3.0])
    rig = rig_for(64, 48, camera_left2world=world)
    d = np.full((48, 64), 25.0, np.float32)
    img = np.zeros((48, 64, 3), np.uint8)
    img[..., 2] = 255  # red in BGR
    cam = cloud_from_disparity(d, rig, img, frame="camera_left")
    wld = cloud_from_disparity(d, rig, img, frame="world")
    assert n_points(cam) == n_points(wld) == 48 * 64
    np.testing.assert_allclose(
        points_of(wld) - points_of(cam), np.tile([1, 2, 3], (48 * 64, 1)), atol=1e-6
    )
    colors = wld.point.colors.numpy()
    assert colors.shape == (48 * 64, 3)
    np.testing.assert_allclose(colors[0], [1.0, 0.0, 0.0])  # stored RGB
    # verged rig: the rectified frame is turned by R1 from the camera frame
    verged = rig_for(64, 48).with_vergence(10.0)
    rect = points_of(cloud_from_disparity(d, verged, frame="rectified"))
    camf = points_of(cloud_from_disparity(d, verged, frame="camera_left"))
    np.testing.assert_allclose(camf, rect @ verged.rectification.R1, atol=1e-9)
    with pytest.raises(InputError, match="frame"):
        cloud_from_disparity(d, rig, frame="tracker")  # type: ignore[arg-type]


def test_pcl_pair_to_cloud(datasets):
    d = datasets / "pcl_stereo"
    from pointshape.calibration.rig import load_rig

    rig = load_rig(d / "rig.json")
    left, right = read_image(d / "stereo_left.png"), read_image(d / "stereo_right.png")
    disp = compute_disparity(left, right, num_disparities=64)
    pcd = cloud_from_disparity(disp, rig, left, max_depth_m=200.0)
    pts = points_of(pcd)
    assert 100_000 < n_points(pcd) < 640 * 480
    assert np.isfinite(pts).all()
    depth = pts[:, 2]
    # street scene, baseline 0.84 m, f = 368.5 px: PCL's example searches 60 px (>= 5.2 m)
    assert depth.min() > 4.0
    assert 10.0 < np.median(depth) < 40.0  # median disparity about 12-13 px: about 24 m
    assert pcd.point.colors.numpy().shape == (n_points(pcd), 3)


# --- horopter -------------------------------------------------------------------------------


def test_horopter_disparity():
    rig = rig_for(64, 48, fixation_distance_m=2.0)
    assert horopter_disparity(rig) == pytest.approx(F_PX * B_M / 2.0)
    assert horopter_disparity(rig, 4.0) == pytest.approx(F_PX * B_M / 4.0)
    verged = rig_for(640, 480).with_vergence(2 * math.degrees(math.atan(B_M / 2 / 0.5)))
    assert verged.fixation_distance == pytest.approx(0.5)
    assert horopter_disparity(verged) == pytest.approx(verged.rectification.focal_px * B_M / 0.5)
    with pytest.raises(InputError, match="fixation"):
        horopter_disparity(rig_for(64, 48))


def test_horopter_fronto_parallel_mask():
    rig = rig_for(64, 48, fixation_distance_m=2.0)  # horopter disparity 25 px
    d = np.full((48, 64), 10.0, np.float32)
    d[:, :32] = 40.0  # nearer than the fixation distance
    d[5, 5] = np.nan
    m = horopter_mask(d, rig, surface="fronto_parallel", median_size=0, min_region_px=0)
    assert m.shape == d.shape and m.dtype == bool
    expected = np.zeros_like(m)
    expected[:, :32] = True
    expected[5, 5] = False
    np.testing.assert_array_equal(m, expected)


def test_horopter_vieth_mueller_circle_known_answer():
    """On the row through the principal point, a plane nearer than the fixation point is
    kept exactly where it lies inside the circle through both centres and the fixation."""
    w, h, zf, z1 = 641, 41, 1.0, 0.9
    rig = rig_for(w, h, fixation_distance_m=zf)
    d = np.full((h, w), F_PX * B_M / z1, np.float32)
    m = horopter_mask(d, rig, median_size=0, min_region_px=0)
    zc = (zf**2 - B_M**2 / 4) / (2 * zf)  # circle centre (B/2, zc), radius zf - zc
    half = math.sqrt((zf - zc) ** 2 - (z1 - zc) ** 2)
    u = np.arange(w)
    x = (u - (w - 1) / 2) * z1 / F_PX
    inside = np.abs(x - B_M / 2) < half
    row = m[(h - 1) // 2]
    assert inside.sum() > 50 and (~inside).sum() > 50
    assert np.sum(row != inside) <= 2  # at most the two boundary pixels differ
    # the fronto-parallel plane keeps every pixel instead
    assert horopter_mask(d, rig, surface="fronto_parallel", median_size=0, min_region_px=0).all()


def test_horopter_cleanup_and_segmentation():
    rig = rig_for(64, 48, fixation_distance_m=2.0)
    d = np.full((48, 64), 10.0, np.float32)
    d[10:40, 10:40] = 40.0
    d[2, 60] = 40.0  # a one-pixel speckle in front
    d[25, 25] = 5.0  # a one-pixel hole
    m = horopter_mask(d, rig, surface="fronto_parallel", median_size=3, min_region_px=20)
    assert not m[2, 60] and m[25, 25]
    assert m[10:40, 10:40].mean() > 0.98 and m.sum() < 31 * 31
    img = np.full((48, 64, 3), 200, np.uint8)
    seg = segment_image(img, m)
    assert (seg[~m] == 0).all() and (seg[m] == 200).all()
    with pytest.raises(InputError, match="mask"):
        segment_image(img, m[:10])
    with pytest.raises(InputError, match="median_size"):
        horopter_mask(d, rig, median_size=4)
    with pytest.raises(InputError, match="surface"):
        horopter_mask(d, rig, surface="cylinder")  # type: ignore[arg-type]


# --- CLI ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def motorcycle_files(tmp_path_factory):
    skdata = pytest.importorskip("skimage.data")
    left, right, gt = skdata.stereo_motorcycle()
    folder = tmp_path_factory.mktemp("moto")
    write_image(folder / "left.png", left[..., ::-1].copy())
    write_image(folder / "right.png", right[..., ::-1].copy())
    np.save(folder / "gt.npy", gt)
    return folder


def test_cli_evaluate_disparity_json(motorcycle_files, capsys):
    f = motorcycle_files
    code = main(
        [
            "evaluate",
            "disparity",
            str(f / "left.png"),
            str(f / "right.png"),
            str(f / "gt.npy"),
            "--json",
        ]
    )
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    data = json.loads(out[-1])
    for key in ("bad1_all", "bad2_all", "coverage", "mae"):
        assert 0 <= data[key] < 5
    assert data["ndisp"] == 64 and data["method"] == "sgbm"
    assert data["bad1_all"] < data["stereobm"]["bad1_all"]
    assert data["bad1_all"] < MAX_BAD1
    assert any("OpenCV StereoBM 21" in line for line in out)


def test_cli_evaluate_disparity_bm(motorcycle_files, capsys):
    f = motorcycle_files
    code = main(
        [
            "evaluate",
            "disparity",
            str(f / "left.png"),
            str(f / "right.png"),
            str(f / "gt.npy"),
            "--json",
            "--method",
            "bm",
            "--ndisp",
            "64",
        ]
    )
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and data["method"] == "bm"
    assert data["bad1_all"] < data["stereobm"]["bad1_all"]


def test_cli_evaluate_disparity_bad_input(motorcycle_files, tmp_path, capsys):
    f = motorcycle_files
    args = ["evaluate", "disparity"]
    assert main([*args, str(tmp_path / "no.png"), str(f / "right.png"), str(f / "gt.npy")]) == 2
    assert "no.png: image not found" in capsys.readouterr().err
    small = write_image(tmp_path / "small.png", np.zeros((10, 10, 3), np.uint8))
    assert main([*args, str(f / "left.png"), str(small), str(f / "gt.npy")]) == 2
    assert "differ in size" in capsys.readouterr().err
    np.save(tmp_path / "gt_small.npy", np.ones((10, 10)))
    assert (
        main([*args, str(f / "left.png"), str(f / "right.png"), str(tmp_path / "gt_small.npy")])
        == 2
    )
    assert "ground truth is 10x10" in capsys.readouterr().err
    assert (
        main([*args, str(f / "left.png"), str(f / "right.png"), str(f / "gt.npy"), "--ndisp", "50"])
        == 2
    )
    assert "multiple of 16" in capsys.readouterr().err
    for name, value in (("gt_huge.npy", 1e30), ("gt_negative.npy", -5.0)):
        np.save(tmp_path / name, np.full(np.load(f / "gt.npy").shape, value, np.float32))
        assert main([*args, str(f / "left.png"), str(f / "right.png"), str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert f"{name}: the ground truth's largest disparity" in err and "--ndisp" in err
    (tmp_path / "broken.png").write_bytes(b"\x89PNG broken")
    assert main([*args, str(tmp_path / "broken.png"), str(f / "right.png"), str(f / "gt.npy")]) == 2
    assert "cannot decode" in capsys.readouterr().err


def test_verged_pair_end_to_end():
    """Raw images of a textured plane seen by verged cameras: rectify, match, reproject; the
    points land on the plane z = 0.7 m of the left camera frame."""
    w, h, z_plane = 640, 480, 0.7
    rig = rig_for(w, h).with_vergence(8.0)
    tex = texture(700, 700, 3)
    corners = np.array(
        [[-0.3, -0.25, z_plane], [0.4, -0.25, z_plane], [0.4, 0.3, z_plane], [-0.3, 0.3, z_plane]]
    )
    src = np.float32([[0, 0], [699, 0], [699, 699], [0, 699]])

    def view(side: str) -> np.ndarray:
        if side == "left":
            rvec, tvec = np.zeros(3), np.zeros(3)
        else:
            rvec, tvec = cv2.Rodrigues(rig.R)[0].ravel(), rig.T
        uv, _ = cv2.projectPoints(corners, rvec, tvec, rig.K_left, rig.dist_left)
        H = cv2.getPerspectiveTransform(src, uv.reshape(-1, 2).astype(np.float32))
        return cv2.warpPerspective(tex, H, (w, h))

    left, right = rig.rectify(view("left"), view("right"))
    d = compute_disparity(left, right, num_disparities=128, fill_holes=False)
    known = np.isfinite(d) & (left > 0)
    assert known.mean() > 0.3
    pts = points_of(cloud_from_disparity(d, rig, mask=known, frame="camera_left"))
    assert np.median(np.abs(pts[:, 2] - z_plane)) < 0.003
    world = points_of(cloud_from_disparity(d, rig, mask=known, frame="world"))
    np.testing.assert_allclose(
        world, pts @ rig.camera_left2world[:3, :3].T + rig.camera_left2world[:3, 3], atol=1e-9
    )


def test_horopter_on_verged_scene():
    """A near board (0.5 m) before a wall (1.2 m), verged cameras fixating at 0.75 m: the
    horopter keeps the board and drops the wall."""
    w, h = 640, 480
    zf = 0.75
    rig = rig_for(w, h).with_vergence(2 * math.degrees(math.atan(B_M / 2 / zf)))
    assert rig.fixation_distance == pytest.approx(zf)

    def warp(tex: np.ndarray, corners: np.ndarray, side: str) -> np.ndarray:
        if side == "left":
            rvec, tvec = np.zeros(3), np.zeros(3)
        else:
            rvec, tvec = cv2.Rodrigues(rig.R)[0].ravel(), rig.T
        uv, _ = cv2.projectPoints(corners, rvec, tvec, rig.K_left, rig.dist_left)
        th, tw = tex.shape[:2]
        src = np.float32([[0, 0], [tw - 1, 0], [tw - 1, th - 1], [0, th - 1]])
        H = cv2.getPerspectiveTransform(src, uv.reshape(-1, 2).astype(np.float32))
        return cv2.warpPerspective(tex, H, (w, h), flags=cv2.INTER_LINEAR)

    def plane(x0, x1, y0, y1, z):
        return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)

    wall = plane(-0.8, 0.9, -0.6, 0.6, 1.2)
    board = plane(-0.04, 0.16, -0.08, 0.08, 0.5)
    wall_tex, board_tex = texture(600, 850, 4), texture(160, 200, 5)
    ones = np.full((160, 200), 255, np.uint8)
    views, truth = {}, None
    for side in ("left", "right"):
        img = warp(wall_tex, wall, side)
        m = warp(ones, board, side) > 127
        img[m] = warp(board_tex, board, side)[m]
        views[side] = img
        if side == "left":
            truth = m
    left, right = rig.rectify(views["left"], views["right"])
    truth_r = rig.rectify(truth.astype(np.uint8) * 255, truth.astype(np.uint8) * 255)[0] > 127
    d = compute_disparity(left, right, num_disparities=num_disparities_for(rig, 0.4))
    mask = horopter_mask(d, rig)
    iou = (mask & truth_r).sum() / (mask | truth_r).sum()
    assert iou > 0.9, iou
    seg = segment_image(left, mask)
    assert (seg[~mask] == 0).all()
