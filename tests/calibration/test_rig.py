"""StereoRig: files, vergence (extrinsics as predicted) and rectification validity."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from pointshape.calibration.rig import (
    StereoRig,
    load_rig,
    matrix_about_y,
    read_rig_json,
    write_rig_json,
)
from pointshape.errors import ConfigError, DataFormatError, InputError
from pointshape.frames import invert_transform, transform_from, transform_points

TOL_PX = 1e-3
K = np.array([[535.0, 0.0, 319.5], [0.0, 535.0, 239.5], [0.0, 0.0, 1.0]])
BASELINE = 0.10


def parallel_rig(**kwargs) -> StereoRig:
    return StereoRig(
        image_size=(640, 480),
        K_left=K,
        dist_left=np.zeros(5),
        K_right=K,
        dist_right=np.zeros(5),
        R=np.eye(3),
        T=[-BASELINE, 0, 0],
        **kwargs,
    )


def scene_points(n: int = 200, seed: int = 0) -> np.ndarray:
    """Points in front of the rig, 0.4..1.5 m away, within the field of view."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.4, 1.5, n)
    x = rng.uniform(-0.25, 0.25, n) * z + BASELINE / 2
    y = rng.uniform(-0.2, 0.2, n) * z
    return np.stack([x, y, z], axis=1)


def project(rig: StereoRig, pts_left: np.ndarray, side: str) -> np.ndarray:
    if side == "left":
        rvec, tvec, Kc, dist = np.zeros(3), np.zeros(3), rig.K_left, rig.dist_left
    else:
        rvec, tvec, Kc, dist = cv2.Rodrigues(rig.R)[0], rig.T, rig.K_right, rig.dist_right
    uv, _ = cv2.projectPoints(pts_left, rvec, tvec, Kc, dist)
    return uv.reshape(-1, 2)


def test_smoke_and_properties():
    rig = parallel_rig()
    assert rig.baseline_m == pytest.approx(BASELINE)
    assert rig.fixation_distance == math.inf
    np.testing.assert_allclose(rig.camera_right2world[:3, 3], [BASELINE, 0, 0])
    # parallel rig, equal principal points: d = f B / Z
    assert rig.disparity_at_depth(2.0) == pytest.approx(535.0 * BASELINE / 2.0)


def test_with_vergence_extrinsics_as_predicted():
    v = 10.0
    rig = parallel_rig().with_vergence(v)
    half = math.radians(v / 2)
    # each camera turned by v/2 toward the other: R = Ry(v), T = Ry(v/2) (-B, 0, 0)
    np.testing.assert_allclose(rig.R, matrix_about_y(math.radians(v)), atol=1e-12)
    np.testing.assert_allclose(
        rig.T, [-BASELINE * math.cos(half), 0, BASELINE * math.sin(half)], atol=1e-12
    )
    assert rig.baseline_m == pytest.approx(BASELINE)
    # the optical axes meet on the midline at B / (2 tan(v/2))
    zf = BASELINE / (2 * math.tan(half))
    assert rig.fixation_distance == pytest.approx(zf)
    left2world = rig.camera_left2world
    right2world = rig.camera_right2world
    c_l, a_l = left2world[:3, 3], left2world[:3, 2]
    c_r, a_r = right2world[:3, 3], right2world[:3, 2]
    np.testing.assert_allclose(c_l, [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(c_r, [BASELINE, 0, 0], atol=1e-12)  # centres stay put
    t_l = zf / a_l[2]
    np.testing.assert_allclose(c_l + t_l * a_l, [BASELINE / 2, 0, zf], atol=1e-12)
    t_r = zf / a_r[2]
    np.testing.assert_allclose(c_r + t_r * a_r, [BASELINE / 2, 0, zf], atol=1e-12)


def test_with_vergence_round_trip_and_tracker():
    tracker2camera = transform_from(np.eye(3), [0.1, 0.2, 0.3])
    world = transform_from(matrix_about_y(0.3), [1.0, 2.0, 3.0])
    rig = parallel_rig(tracker2camera=tracker2camera, camera_left2world=world)
    back = rig.with_vergence(7.0).with_vergence(0.0)
    np.testing.assert_allclose(back.R, rig.R, atol=1e-12)
    np.testing.assert_allclose(back.T, rig.T, atol=1e-12)
    np.testing.assert_allclose(back.camera_left2world, world, atol=1e-12)
    verged = rig.with_vergence(7.0)
    # a tracker point has the same world position before and after the cameras turn
    p = np.array([[0.3, -0.1, 0.5]])
    before = transform_points(world @ tracker2camera, p)
    after = transform_points(verged.camera_left2world @ verged.tracker2camera, p)
    np.testing.assert_allclose(after, before, atol=1e-12)


@pytest.mark.parametrize("vergence", [0.0, 6.0, 15.0])
def test_rectification_epipolar_lines_horizontal(vergence):
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    rig = StereoRig(
        image_size=(640, 480),
        K_left=K,
        dist_left=dist,
        K_right=K * [[1.01], [1.01], [1]],
        dist_right=dist * 0.9,
        R=np.eye(3),
        T=[-BASELINE, 0, 0],
    )
    rig = rig.with_vergence(vergence)
    pts = scene_points()
    uv_l, uv_r = project(rig, pts, "left"), project(rig, pts, "right")
    inside = ((uv_l >= 0) & (uv_l < [640, 480])).all(1) & ((uv_r >= 0) & (uv_r < [640, 480])).all(1)
    assert inside.sum() > 100
    rl = rig.rectify_points(uv_l[inside], "left")
    rr = rig.rectify_points(uv_r[inside], "right")
    # corresponding points share their row after rectification
    np.testing.assert_allclose(rl[:, 1], rr[:, 1], atol=TOL_PX)
    # and Q turns (u, v, d) back into the same 3-D point, in the left camera frame
    d = rl[:, 0] - rr[:, 0]
    assert (d > 0).all()
    uvd1 = np.column_stack([rl, d, np.ones(len(d))])
    X = uvd1 @ rig.Q.T
    X = X[:, :3] / X[:, 3:]
    X_cam = transform_points(rig.rectification.rectified2camera_left, X)
    np.testing.assert_allclose(X_cam, pts[inside], rtol=1e-4, atol=1e-5)


def test_rectified_images_rows_match():
    """Image-level check: a textured plane seen by verged cameras, rectified, has equal rows."""
    rig = parallel_rig().with_vergence(8.0)
    rng = np.random.default_rng(1)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (600, 600), dtype=np.uint8), (0, 0), 2)

    # plane z = 0.7 m in the left camera frame, texture 1 px = 1 mm, centred on the midline
    def render(side: str) -> np.ndarray:
        h_pts = np.array([[-0.25, -0.25], [0.35, -0.25], [0.35, 0.35], [-0.25, 0.35]])
        corners = np.column_stack([h_pts + [BASELINE / 2 - 0.05, -0.05], np.full(4, 0.7)])
        uv = project(rig, corners, side).astype(np.float32)
        src = np.float32([[0, 0], [599, 0], [599, 599], [0, 599]])
        H = cv2.getPerspectiveTransform(src, uv)
        return cv2.warpPerspective(texture, H, (640, 480))

    left, right = render("left"), render("right")

    def row_shifts(img_l: np.ndarray, img_r: np.ndarray) -> list[int]:
        # row of each textured left patch's best match (normalised correlation) in the right
        shifts = []
        for y in range(60, 440, 60):
            for x in range(80, 600, 80):
                patch = img_l[y - 10 : y + 11, x - 10 : x + 11]
                if patch.std() < 5 or (patch == 0).any():
                    continue
                res = cv2.matchTemplate(img_r, patch, cv2.TM_CCOEFF_NORMED)
                _, _, _, best = cv2.minMaxLoc(res)
                shifts.append(best[1] + 10 - y)
        return shifts

    rect = row_shifts(*rig.rectify(left, right))
    raw = row_shifts(left, right)
    assert len(rect) >= 20
    assert max(abs(s) for s in rect) <= 1
    assert max(abs(s) for s in raw) >= 4  # the check can fail: verged raw rows differ


def test_json_round_trip(tmp_path):
    rig = parallel_rig(tracker2camera=np.eye(4)).with_vergence(5.0)
    path = write_rig_json(rig, tmp_path / "rig.json")
    back = read_rig_json(path)
    for key in (
        "K_left",
        "dist_left",
        "K_right",
        "dist_right",
        "R",
        "T",
        "camera_left2world",
        "tracker2camera",
    ):
        np.testing.assert_allclose(getattr(back, key), getattr(rig, key))
    assert back.vergence_deg == 5.0
    assert back.fixation_distance == pytest.approx(rig.fixation_distance)
    assert load_rig(path).image_size == (640, 480)


def test_pcl_rig(datasets):
    rig = load_rig(datasets / "pcl_stereo" / "rig.json")
    assert rig.baseline_m == pytest.approx(0.8387445)
    np.testing.assert_allclose(rig.rectification.R1, np.eye(3), atol=1e-12)
    assert rig.Q[2, 3] == pytest.approx(368.5347)


def test_json_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"image_size": [640, 480],\n "K_left": }')
    with pytest.raises(DataFormatError, match=r"bad.json:2: invalid JSON"):
        read_rig_json(bad)
    data = parallel_rig().to_dict()
    del data["T"]
    (tmp_path / "m.json").write_text(json.dumps(data))
    with pytest.raises(DataFormatError, match="missing key.*T"):
        read_rig_json(tmp_path / "m.json")
    data = parallel_rig().to_dict()
    data["K_left"] = [[1, 0], [0, 1]]
    (tmp_path / "k.json").write_text(json.dumps(data))
    with pytest.raises(DataFormatError, match=r"K_left of shape \(3, 3\)"):
        read_rig_json(tmp_path / "k.json")
    with pytest.raises(DataFormatError, match="not found"):
        read_rig_json(tmp_path / "none.json")
    with pytest.raises(DataFormatError, match="unknown rig file type"):
        load_rig(tmp_path / "rig.txt")


def test_bad_input():
    with pytest.raises(InputError, match="vergence"):
        parallel_rig().with_vergence(95.0)
    with pytest.raises(InputError, match="no baseline"):
        StereoRig((640, 480), K, np.zeros(5), K, np.zeros(5), np.eye(3), [0, 0, 0])
    with pytest.raises(InputError, match="proper rotation"):
        StereoRig((640, 480), K, np.zeros(5), K, np.zeros(5), -np.eye(3), [-0.1, 0, 0])
    with pytest.raises(InputError, match="coefficients"):
        StereoRig((640, 480), K, np.zeros(3), K, np.zeros(5), np.eye(3), [-0.1, 0, 0])
    with pytest.raises(InputError, match="image_size"):
        parallel_rig().rectify(np.zeros((10, 10), np.uint8), np.zeros((10, 10), np.uint8))


# --- device config --------------------------------------------------------------------------


def test_device_config(configs_dir):
    rig = load_rig(configs_dir / "devices" / "stereo_rig.yaml")
    assert rig.image_size == (640, 480)
    assert rig.vergence_deg == pytest.approx(9.527)
    assert rig.fixation_distance == pytest.approx(0.60, abs=1e-3)
    assert rig.baseline_m == pytest.approx(0.10)
    np.testing.assert_allclose(rig.R, matrix_about_y(math.radians(9.527)), atol=1e-12)


def test_config_from_calibration_json(tmp_path):
    base = parallel_rig()
    write_rig_json(base, tmp_path / "calib.json")
    cfg = tmp_path / "rig.yaml"
    cfg.write_text(
        "calibration: calib.json\nvergence_deg: 4.0\nfixation_distance_m: 2.5\n"
        "camera_left2world:\n  translation_m: [0, 0, 1.0]\n"
    )
    rig = load_rig(cfg)
    np.testing.assert_allclose(rig.T, base.with_vergence(4.0).T)
    assert rig.fixation_distance == 2.5
    np.testing.assert_allclose(
        invert_transform(rig.camera_left2world)[:3, 3],
        -rig.camera_left2world[:3, :3].T @ [0, 0, 1.0],
    )


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "image_size: [640, 480]\nleft: {fx: 500, fy: 500, cx: 1, cy: 1}\nbaseline_m: 0.1\n"
            "colour: red\n",
            r"rig.yaml:4: colour: unknown key",
        ),
        ("image_size: [640, 480]\nbaseline_m: -0.1\n", r"rig.yaml:2: baseline_m"),
        ("calibration: c.json\nbaseline_m: 0.1\n", "either 'calibration' or inline"),
        ("image_size: [640, 480]\nbaseline_m: 0.1\n", "needs left, right"),
        ("calibration: missing.json\n", "missing.json: rig file not found"),
        (
            "image_size: [640, 480]\nleft: {fx: 500, fy: 500, cx: 1, cy: 1}\n"
            "right: {fx: 500, fy: 500, cx: 1, cy: 1}\nbaseline_m: 0.1\nvergence_deg: 120\n",
            r"rig.yaml:5: vergence_deg",
        ),
    ],
)
def test_config_errors(tmp_path, text, message):
    cfg = tmp_path / "rig.yaml"
    cfg.write_text(text)
    with pytest.raises((ConfigError, DataFormatError), match=message):
        load_rig(cfg)


def test_same_vergence_convention_as_the_simulator():
    """The stereo simulator's verged rig JSON equals StereoRig.with_vergence of its parallel
    one (the contract between pointshape.sim.stereo and this module)."""
    sim = pytest.importorskip("pointshape.sim.stereo")
    parallel = StereoRig.from_dict(sim.make_rig(vergence_deg=0.0).to_dict())
    verged = StereoRig.from_dict(sim.make_rig(vergence_deg=7.7).to_dict())
    ours = parallel.with_vergence(7.7)
    for key in ("R", "T", "camera_left2world"):
        np.testing.assert_allclose(getattr(ours, key), getattr(verged, key), atol=1e-9)
    assert ours.fixation_distance == pytest.approx(verged.fixation_distance)
