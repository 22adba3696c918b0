"""The shipped mug session (datasets/mug_session): present, small, what its README's
commands produce, and what it promises (only touch sees the handle and the back)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointshape import render
from pointshape.frames import matrix_from_euler_zyx
from pointshape.io.liberty import read_liberty_ascii
from pointshape.sim import load_object, simulate_exploration
from pointshape.sim.writer import write_simulation

ROOT = Path(__file__).resolve().parents[2]
SESSION = ROOT / "datasets" / "mug_session"
OBJECT = ROOT / "configs" / "objects" / "mug_handle_away.yaml"
SCENE = ROOT / "configs" / "scenes" / "mug_table.yaml"

#: Tolerances, in one place.
RERENDER_GREY_TOL = 1.0  # mean absolute difference of a re-render, grey levels
RERENDER_DEPTH_TOL_M = 1e-5  # median depth difference of a re-render
NEAR_HANDLE_M = 0.002  # a pixel whose 3-D point is this close to the handle "sees" it


def _depth_points(pair: str = "mug", side: str = "left"):
    rig = json.loads((SESSION / "stereo" / pair / "rig.json").read_text())
    depth = np.load(SESSION / "stereo" / pair / "depth.npy")
    K, c2w = np.array(rig["K_left"]), np.array(rig["camera_left2world"])
    v, u = np.mgrid[0 : depth.shape[0], 0 : depth.shape[1]]
    f = np.isfinite(depth)
    z = depth[f]
    P = np.c_[(u[f] - K[0, 2]) / K[0, 0] * z, (v[f] - K[1, 2]) / K[1, 1] * z, z]
    return P @ c2w[:3, :3].T + c2w[:3, 3]


def test_files_layout_and_size():
    for f in (
        "recording.txt",
        "truth.json",
        "README.md",
        "stereo/mug/left.png",
        "stereo/mug/right.png",
        "stereo/mug/rig.json",
        "stereo/mug/depth.npy",
        "stereo/truth.json",
    ):
        assert (SESSION / f).is_file(), f
    total = sum(p.stat().st_size for p in SESSION.rglob("*") if p.is_file())
    assert total < 3_000_000
    readme = (SESSION / "README.md").read_text()
    assert "pointshape simulate configs/objects/mug_handle_away.yaml" in readme
    assert "pointshape simulate-stereo configs/scenes/mug_table.yaml" in readme
    assert "BSD-3-Clause" in readme


def test_recording_and_truth_match_the_simulator(tmp_path):
    sim = simulate_exploration(
        load_object(OBJECT), duration_s=60, rate_hz=15, sensor_offset_m=0.006, seed=0
    )
    write_simulation(tmp_path, sim, units="cm")
    new = np.loadtxt(tmp_path / "recording.txt", dtype=str)[:, 1:].astype(float)
    old = np.loadtxt(SESSION / "recording.txt", dtype=str)[:, 1:].astype(float)
    np.testing.assert_allclose(new, old, atol=1.1e-3, rtol=0, err_msg="stale: regenerate")
    t_new = json.loads((tmp_path / "truth.json").read_text())
    t_old = json.loads((SESSION / "truth.json").read_text())
    assert t_new["phases"] == t_old["phases"]
    assert t_new["outlier_intervals_s"] == t_old["outlier_intervals_s"]
    assert t_new["primitives"] == t_old["primitives"]


def test_touch_reaches_the_handle_and_the_back():
    truth = json.loads((SESSION / "truth.json").read_text())
    rec = read_liberty_ascii(
        SESSION / "recording.txt", units="cm", stations={1: "thumb", 2: "index"}, sample_rate_hz=15
    )
    R = matrix_from_euler_zyx(rec.euler_deg, degrees=True)
    contacts = rec.position + truth["sensor_offset_m"][2] * R[:, :, 2]
    obj = load_object(OBJECT)
    d = obj.distances(contacts)
    on_handle = np.abs(d[:, 1]) < 0.0015
    on_body = np.abs(d[:, 0]) < 0.0015
    assert on_handle.sum() > 150
    assert np.sum(on_body & (contacts[:, 1] > 0.01)) > 300  # the back, away from the head


def test_stereo_sees_neither_the_handle_nor_the_back():
    obj = load_object(OBJECT)
    P = _depth_points()
    d = obj.distances(P)
    seen = np.abs(d).min(axis=1) < 1e-3
    assert seen.sum() > 5000  # the mug fills ~10k pixels
    assert not np.any(d[:, 1] < NEAR_HANDLE_M)
    assert P[seen, 1].max() < 0.0401  # nothing beyond the top's far edge
    side = seen & (P[:, 2] < 0.099)
    assert P[side, 1].max() < 0.01  # of the wall, only the front half


def test_stereo_truth_and_rig_agree_with_the_touch_truth():
    tactile = json.loads((SESSION / "truth.json").read_text())
    stereo = json.loads((SESSION / "stereo" / "truth.json").read_text())
    strip = [{k: v for k, v in p.items() if k != "n_samples"} for p in tactile["primitives"]]
    assert stereo["object"]["primitives"] == strip
    rig = json.loads((SESSION / "stereo" / "mug" / "rig.json").read_text())
    np.testing.assert_allclose(rig["tracker2world"], tactile["tracker2world"])
    c2w = np.array(rig["camera_left2world"])
    np.testing.assert_allclose(np.array(rig["tracker2camera"]), np.linalg.inv(c2w), atol=1e-12)


@pytest.mark.slow
def test_a_rerender_gives_the_shipped_images(tmp_path):
    import cv2

    from pointshape.sim.stereo import simulate_stereo

    ok, reason = render.probe()
    if not ok:
        pytest.skip(f"offscreen rendering unavailable: {reason}")
    simulate_stereo(SCENE, tmp_path / "stereo")
    for name in ("left.png", "right.png"):
        a = cv2.imread(str(tmp_path / "stereo" / "mug" / name)).astype(float)
        b = cv2.imread(str(SESSION / "stereo" / "mug" / name)).astype(float)
        assert np.abs(a - b).mean() < RERENDER_GREY_TOL, name
    da = np.load(tmp_path / "stereo" / "mug" / "depth.npy")
    db = np.load(SESSION / "stereo" / "mug" / "depth.npy")
    both = np.isfinite(da) & np.isfinite(db)
    assert both.mean() > 0.99 * np.isfinite(db).mean()
    assert np.median(np.abs(da[both] - db[both])) < RERENDER_DEPTH_TOL_M
    # the rig by value: its transforms are composed, so the last bit of a float may differ
    made = json.loads((tmp_path / "stereo" / "mug" / "rig.json").read_text())
    shipped = json.loads((SESSION / "stereo" / "mug" / "rig.json").read_text())
    assert made.keys() == shipped.keys()
    for key, value in shipped.items():
        if isinstance(value, str | bool) or value is None:
            assert made[key] == value, key
        else:
            np.testing.assert_allclose(made[key], value, rtol=0, atol=1e-12, err_msg=key)
