"""Stereo simulator: rig geometry, rendered truth (depth, disparity, marker projections), config
errors, determinism, and the shipped session in datasets/wine_bottle/stereo."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pointshape.errors import ConfigError, InputError
from pointshape.sim import stereo as S

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "datasets" / "wine_bottle" / "stereo"
SCENE = ROOT / "configs" / "scenes" / "wine_bottle_table.yaml"

#: Tolerances, in one place.
DEPTH_TOL_M = 1e-4  # rendered depth vs the analytic plane
MARKER_TOL_PX = 1.0  # white-blob centroid vs the rig's projection of the tape centre
RIG_JSON_KEYS = {
    "image_size",
    "K_left",
    "dist_left",
    "K_right",
    "dist_right",
    "R",
    "T",
    "vergence_deg",
    "fixation_distance_m",
    "camera_left2world",
    "tracker2camera",
}


def _small_scene(folder: Path, **over) -> Path:
    """A fast version of the shipped scene: 320x240, 1 pair + a verged one, 6 positions."""
    cfg = yaml.safe_load(SCENE.read_text())
    cfg["object"] = str(ROOT / "configs" / "objects" / "wine_bottle.yaml")
    cfg["rig"].update(image_size=[320, 240], fx=400.0)
    cfg["calibration"].update(n_positions=6, margin_px=25)
    cfg["png_compression"] = 1
    cfg.update(over)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.fixture(scope="module")
def session(renderer, tmp_path_factory):
    base = tmp_path_factory.mktemp("stereo")
    scene = _small_scene(base / "cfg")
    summary = S.simulate_stereo(scene, base / "out")
    return base / "out", summary, scene


# ------------------------------------------------------------------------- rig geometry


def test_parallel_rig_opencv_convention():
    rig = S.make_rig(baseline_m=0.1, vergence_deg=0.0)
    A = rig.left2right
    np.testing.assert_allclose(A[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(A[:3, 3], [-0.1, 0, 0], atol=1e-12)  # x_right = x_left - B
    assert math.isinf(rig.fixation_distance)
    d = rig.to_dict()
    assert d["fixation_distance_m"] is None and d["image_size"] == [640, 480]
    np.testing.assert_allclose(d["K_left"], [[800, 0, 319.5], [0, 800, 239.5], [0, 0, 1]])
    # a point 1 m straight ahead of the left camera: disparity fx B / Z = 80 px
    p = rig.camera_left2world @ [0.0, 0.0, 1.0, 1.0]
    ul, ur = rig.project(p[None, :3], "left")[0], rig.project(p[None, :3], "right")[0]
    np.testing.assert_allclose(ul, [319.5, 239.5], atol=1e-9)
    np.testing.assert_allclose(ul - ur, [80.0, 0.0], atol=1e-9)


def test_fixating_rig_axes_meet_at_the_target():
    target = np.array([0.4, 0.0, 0.15])
    rig = S.make_rig(vergence_deg="fixate", look_at=target)
    dist = np.linalg.norm(target - rig.head2world[:3, 3])
    assert rig.fixation_distance == pytest.approx(dist, rel=1e-12)
    assert rig.vergence_deg == pytest.approx(math.degrees(2 * math.atan(0.05 / dist)))
    for side in ("left", "right"):
        np.testing.assert_allclose(rig.project(target[None], side)[0], [319.5, 239.5], atol=1e-9)
    # the left camera turns toward the right one: about +y by half the vergence
    R = rig.left2right[:3, :3]
    np.testing.assert_allclose(np.degrees(np.arccos((np.trace(R) - 1) / 2)), rig.vergence_deg)


def test_rig_matches_calibration_rig_loader(tmp_path):
    """The calibration module reads the rig JSON and turns it the same way (with_vergence)."""
    rig_mod = pytest.importorskip("pointshape.calibration.rig")
    par = S.make_rig()
    ver = S.make_rig(vergence_deg=7.0)
    t2w = np.eye(4)
    (tmp_path / "p.json").write_text(json.dumps(S.rig_json(par, t2w)))
    (tmp_path / "v.json").write_text(json.dumps(S.rig_json(ver, t2w)))
    a = rig_mod.read_rig_json(tmp_path / "p.json").with_vergence(7.0)
    b = rig_mod.read_rig_json(tmp_path / "v.json")
    for key in ("R", "T", "camera_left2world", "tracker2camera"):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), atol=1e-12)
    assert b.fixation_distance == pytest.approx(ver.fixation_distance)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"baseline_m": 0.0},
        {"vergence_deg": 95.0},
        {"fx": -1.0},
        {"image_size": (8, 8)},
        {"position": (0, 0, 0), "look_at": (0, 0, 0)},
    ],
)
def test_make_rig_bad_input(kwargs):
    with pytest.raises(InputError):
        S.make_rig(**kwargs)


def test_horopter_mask_vieth_mueller():
    """On the midline, points nearer than the fixation distance are in front of the horopter."""
    rig = S.make_rig(
        image_size=(64, 48),
        fx=100.0,
        vergence_deg=2 * math.degrees(math.atan(0.05 / 0.8)),
        position=(0, 0, 0),
        look_at=(0, 1, 0),
    )
    assert rig.fixation_distance == pytest.approx(0.8)
    # the left camera is toed in: the midline is not its optical axis, so put depth on its rays
    depth = np.full((48, 64), np.inf, np.float32)
    for z, col in ((0.6, 10), (0.79, 20), (0.81, 30), (1.2, 40)):
        depth[:, col] = z
    m = S.horopter_mask(depth, rig)
    assert m.shape == (48, 64) and m.dtype == bool
    assert not m[:, 0].any()  # nothing there
    # near the centre row the subtended angle falls with distance
    assert m[24, 10] and not m[24, 40]
    assert m[:, 10].all() and not m[:, 40].any()


# ------------------------------------------------------------------------------ geometry


def test_noise_texture_seeded_range_and_detail():
    a = S.noise_texture(64, 96, 16.0, np.random.default_rng(3))
    b = S.noise_texture(64, 96, 16.0, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (64, 96) and a.min() >= 0 and a.max() <= 1
    assert a.std() > 0.15  # strong contrast
    # high-frequency detail: neighbouring texels 4 apart decorrelate
    assert np.corrcoef(a[:, :-16].ravel(), a[:, 16:].ravel())[0, 1] < 0.5


def test_revolved_and_plane_meshes():
    m = S.revolved_mesh([0, 0, 0.1], [0, 0, 1], 0.2, 0.04, 0.02, n_around=12, n_along=2)
    assert m["vertices"].shape == (3 * 13, 3) and m["triangles"].shape == (2 * 12 * 2, 3)
    assert m["uvs"].shape == (3 * len(m["triangles"]), 2)
    r = np.linalg.norm(m["vertices"][:, :2], axis=1)
    np.testing.assert_allclose(np.sort(np.unique(np.round(r, 12))), [0.02, 0.03, 0.04])
    p = S.plane_mesh([0, 0, 0], [1, 0, 0], [0, 1, 0], 2.0, 1.0, n=2)
    assert p["vertices"].shape == (9, 3) and p["triangles"].shape == (16, 3)
    np.testing.assert_allclose(p["vertices"].max(0), [2, 1, 0])


# -------------------------------------------------------------------------------- config


def _write(tmp_path, text):
    p = tmp_path / "scene.yaml"
    p.write_text(text)
    return p


def test_config_errors_name_file_line_and_key(tmp_path):
    p = _write(
        tmp_path,
        "name: s\nrig:\n  fx: -1\n  focal: 3\npairs:\n  - name: a\n"
        "    vergence_deg: 4\n    disparity: true\n",
    )
    with pytest.raises(ConfigError) as info:
        S.load_scene(p)
    msg = str(info.value)
    assert f"{p}:3: rig.fx" in msg
    assert f"{p}:4: rig.focal: unknown key" in msg
    assert "disparity ground truth is written only for vergence_deg 0" in msg


def test_config_missing_object_and_bad_transform(tmp_path):
    with pytest.raises(ConfigError, match=r"scene.yaml:2: object: .*no such"):
        S.load_scene(_write(tmp_path, "name: s\nobject: nothere.yaml\n"))
    obj = ROOT / "configs" / "objects" / "wine_bottle.yaml"
    with pytest.raises(ConfigError, match=r"scene.yaml:3: tracker2world: .*last row"):
        S.load_scene(
            _write(
                tmp_path,
                f"name: s\nobject: {obj}\ntracker2world: "
                "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]\n",
            )
        )
    with pytest.raises(ConfigError, match="names repeat"):
        S.load_scene(_write(tmp_path, f"name: s\nobject: {obj}\npairs:\n  - name: calibration\n"))
    with pytest.raises(ConfigError, match="not both"):
        S.load_scene(
            _write(
                tmp_path,
                f"name: s\nobject: {obj}\npairs:\n  - name: a\n"
                "    vergence_deg: 3\n    fixation_distance_m: 0.8\n",
            )
        )


def test_shipped_scene_config_is_valid():
    cfg, obj = S.load_scene(SCENE)
    assert obj.name == "wine_bottle.yaml" and cfg.calibration.n_positions >= 25


# ------------------------------------------------------------------------ rendered truth


def test_session_files(session):
    out, summary, _ = session
    for f in (
        "truth.json",
        "README.md",
        "bottle/left.png",
        "bottle/right.png",
        "bottle/depth.npy",
        "bottle/disparity.npy",
        "bottle/rig.json",
        "bottle_verged/horopter_mask.png",
        "calibration/positions.csv",
        "calibration/pairs_truth.csv",
        "calibration/rig.json",
        "calibration/left_005.png",
    ):
        assert (out / f).is_file(), f
    left = cv2.imread(str(out / "bottle/left.png"))
    assert left.shape == (240, 320, 3)
    assert RIG_JSON_KEYS <= set(json.loads((out / "calibration/rig.json").read_text()))
    assert summary["calibration"]["n_positions"] == 6
    assert "pointshape simulate-stereo" in (out / "README.md").read_text()


def test_depth_of_the_table_plane_is_analytic(session):
    out, _, _ = session
    rig = json.loads((out / "bottle/rig.json").read_text())
    depth = np.load(out / "bottle/depth.npy")
    assert depth.dtype == np.float32 and depth.shape == (240, 320)
    K, c2w = np.array(rig["K_left"]), np.array(rig["camera_left2world"])
    v, u = np.mgrid[200:240, 0:320]  # the bottom rows see the table (z = 0) ...
    beside = (u < 120) | (u > 200)  # ... beside the bottle
    ray = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1)
    ray_w = ray @ c2w[:3, :3].T
    z_analytic = -c2w[2, 3] / ray_w[..., 2]  # camera z where the ray meets z_world = 0
    np.testing.assert_allclose(depth[200:240][beside], z_analytic[beside], atol=DEPTH_TOL_M)


def test_disparity_truth_aligns_the_pair(session):
    """Right image sampled at u - d(u, v) reproduces the left image (parallel rig)."""
    out, _, _ = session
    rig = json.loads((out / "bottle/rig.json").read_text())
    depth = np.load(out / "bottle/depth.npy")
    disp = np.load(out / "bottle/disparity.npy")
    fin = np.isfinite(depth)
    np.testing.assert_allclose(
        disp[fin], rig["K_left"][0][0] * rig["baseline_m"] / depth[fin], rtol=1e-6
    )
    L = cv2.imread(str(out / "bottle/left.png")).astype(np.float32)
    R = cv2.imread(str(out / "bottle/right.png")).astype(np.float32)
    v, u = np.mgrid[0:240, 0:320].astype(np.float32)

    def err(shift):
        warped = cv2.remap(R, u - disp + shift, v, cv2.INTER_LINEAR)
        ok = np.isfinite(disp) & (u - disp > 2)
        return np.median(np.abs(warped - L).mean(-1)[ok])

    assert err(0.0) < 2.0  # grey levels: matches except at occlusions
    assert err(1.0) > 3 * err(0.0)  # a one-pixel error would show


def test_markers_land_where_the_rig_projects_them(session):
    """The white tape's centroid in each image is within 1 px of the truth in positions.csv,
    and that truth is the rig's projection of the true marker centre."""
    out, _, _ = session
    rig = json.loads((out / "calibration/rig.json").read_text())
    K = np.array(rig["K_left"])
    R, T = np.array(rig["R"]), np.array(rig["T"])
    rows = list(csv.DictReader((out / "calibration/positions.csv").open()))
    assert len(rows) == 6
    for r in rows:
        pc = np.array([float(r[f"camera_{a}"]) for a in "xyz"])
        for side, p in (("left", pc), ("right", R @ pc + T)):
            uv_truth = np.array([float(r[f"{side}_u"]), float(r[f"{side}_v"])])
            np.testing.assert_allclose((K @ p)[:2] / p[2], uv_truth, atol=1e-6)
            img = cv2.imread(str(out / "calibration" / r[f"{side}_image"]), cv2.IMREAD_GRAYSCALE)
            ys, xs = np.nonzero(img > 200)
            assert len(xs) > 10
            assert np.hypot(xs.mean() - uv_truth[0], ys.mean() - uv_truth[1]) < MARKER_TOL_PX


def test_calibration_truth_is_consistent(session):
    out, summary, _ = session
    t2c = np.array(json.loads((out / "calibration/rig.json").read_text())["tracker2camera"])
    np.testing.assert_allclose(t2c, summary["calibration"]["tracker2camera"])
    pairs = np.loadtxt(out / "calibration/pairs_truth.csv", delimiter=",", skiprows=1)
    assert pairs.shape == (6, 6)
    np.testing.assert_allclose(pairs[:, :3] @ t2c[:3, :3].T + t2c[:3, 3], pairs[:, 3:], atol=1e-8)
    rows = list(csv.DictReader((out / "calibration/positions.csv").open()))
    reported = np.array([[float(r[f"tracker_{a}"]) for a in "xyz"] for r in rows])
    noise = reported - pairs[:, :3]  # zero marker offset: the tracker reports the tape centre
    assert 0 < np.sqrt((noise**2).sum(1).mean()) < 3 * 0.0008


def test_simulation_is_deterministic(session, tmp_path):
    out, _, scene = session
    S.simulate_stereo(scene, tmp_path / "again")
    for f in sorted(p for p in out.rglob("*") if p.is_file() and p.name != "README.md"):
        assert (tmp_path / "again" / f.relative_to(out)).read_bytes() == f.read_bytes(), f


# ------------------------------------------------------------------------ shipped session


def test_shipped_session(datasets):
    d = datasets / "wine_bottle" / "stereo"
    assert (d / "README.md").read_text().count("pointshape simulate-stereo") == 1
    total = sum(p.stat().st_size for p in d.rglob("*") if p.is_file())
    assert total < 5_000_000
    rig = json.loads((d / "calibration/rig.json").read_text())
    assert RIG_JSON_KEYS <= set(rig)
    assert rig["image_size"] == [640, 480] and rig["baseline_m"] == pytest.approx(0.10)
    rows = list(csv.DictReader((d / "calibration/positions.csv").open()))
    assert len(rows) >= 25
    for r in rows:
        assert (d / "calibration" / r["left_image"]).is_file()
        assert (d / "calibration" / r["right_image"]).is_file()
    pairs = np.loadtxt(d / "calibration/pairs_truth.csv", delimiter=",", skiprows=1)
    t2c = np.array(rig["tracker2camera"])
    np.testing.assert_allclose(pairs[:, :3] @ t2c[:3, :3].T + t2c[:3, 3], pairs[:, 3:], atol=1e-8)
    depth = np.load(d / "bottle/depth.npy")
    disp = np.load(d / "bottle/disparity.npy")
    assert depth.shape == disp.shape == (480, 640) and np.isfinite(disp).all()
    verged = json.loads((d / "bottle_verged/rig.json").read_text())
    assert verged["vergence_deg"] > 0 and verged["fixation_distance_m"] == pytest.approx(0.85)
    mask = cv2.imread(str(d / "bottle_verged/horopter_mask.png"), cv2.IMREAD_GRAYSCALE)
    assert 0.1 < (mask > 127).mean() < 0.6
