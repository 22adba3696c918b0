"""Stereo pipeline steps: the shipped pipelines run, and bad input gives clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointshape.calibration.rig import load_rig
from pointshape.cli import main
from pointshape.errors import ConfigError, DataFormatError, InputError
from pointshape.io.images import read_image, write_image
from pointshape.io.rig import write_rig_json
from pointshape.pipeline import load_pipeline, parse_pipeline, run_pipeline


def test_stereo_calibration_pipeline(pipelines_dir, tmp_path):
    report = run_pipeline(
        load_pipeline(pipelines_dir / "stereo_calibration.yaml"), tmp_path / "run"
    )
    out = report.out_dir
    res = report.result["stereo_calibration"]
    assert res["rms_px"] <= 0.65
    assert abs(res["baseline_m"] - 0.0998) <= 0.01 * 0.0998
    assert len(res["views_used"]) == 13
    for name in (
        "stereo_calibration.yml",
        "stereo_calibration.json",
        "rectified_pair.png",
        "result.json",
        "manifest.json",
    ):
        assert (out / name).is_file(), name
    assert read_image(out / "rectified_pair.png").shape == (480, 1280, 3)
    assert load_rig(out / "stereo_calibration.json").baseline_m == pytest.approx(res["baseline_m"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert "rectified_pair.png" in manifest["outputs"]


def test_stereo_depth_pipeline_cli(pipelines_dir, tmp_path, capsys):
    out = tmp_path / "depth"
    assert main(["run", str(pipelines_dir / "stereo_depth.yaml"), "--out", str(out)]) == 0
    res = json.loads((out / "result.json").read_text())["stereo"]
    assert res["disparity"]["method"] == "sgbm"
    assert res["cloud"]["frame"] == "world" and res["cloud"]["n_points"] > 100_000
    assert 0.05 < res["horopter"]["kept_fraction"] < 0.95
    for name in ("stereo.ply", "disparity.png", "segmented.png"):
        assert (out / name).is_file()


def _pipeline(steps, folder):
    return parse_pipeline(
        {"name": "t", "input": str(folder), "steps": steps}, source=folder / "p.yaml"
    )


def _pair_folder(tmp_path, size=(64, 48), rig_size=None):
    from pointshape.calibration.rig import StereoRig

    w, h = size
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (h, w + 8), dtype=np.uint8)
    folder = tmp_path / "pair"
    folder.mkdir()
    write_image(folder / "left.png", img[:, :w])
    write_image(folder / "right.png", img[:, 8 : 8 + w])
    K = np.array([[100.0, 0, w / 2], [0, 100.0, h / 2], [0, 0, 1]])
    rw, rh = rig_size or size
    rig = StereoRig(
        (rw, rh), K, np.zeros(5), K, np.zeros(5), np.eye(3), [-0.1, 0, 0], fixation_distance_m=1.5
    )
    write_rig_json(rig, folder / "rig.json")
    return folder


def test_read_stereo_to_cloud_in_world(tmp_path):
    folder = _pair_folder(tmp_path)
    steps = [
        {"op": "read_stereo", "rectify": False},
        {"op": "disparity", "nearest_m": 1.0},
        {"op": "horopter"},
        {"op": "stereo_cloud", "output": "s", "horopter_only": True},
        {"op": "export_image", "image": "horopter_mask"},
    ]
    report = run_pipeline(_pipeline(steps, folder), tmp_path / "out")
    res = report.result["stereo"]
    assert res["disparity"]["median_px"] == pytest.approx(8, abs=0.5)
    assert res["disparity"]["num_disparities"] == 16  # f B / 1 m = 10 px
    # 8 px at f = 100 px, B = 0.1 m: 1.25 m, nearer than the fixation at 1.5 m: kept
    assert res["horopter"]["kept_fraction"] > 0.8
    assert res["cloud"]["n_points"] > 0.7 * 64 * 48
    assert (report.out_dir / "horopter_mask.png").is_file()


def test_step_order_errors(tmp_path):
    folder = _pair_folder(tmp_path)
    with pytest.raises(ConfigError, match="needs the stereo left.*read_stereo"):
        run_pipeline(_pipeline([{"op": "disparity"}], folder), tmp_path / "o1")
    with pytest.raises(ConfigError, match="needs the stereo mask.*horopter"):
        run_pipeline(
            _pipeline(
                [
                    {"op": "read_stereo"},
                    {"op": "disparity", "num_disparities": 16},
                    {"op": "stereo_cloud", "horopter_only": True},
                ],
                folder,
            ),
            tmp_path / "o2",
        )
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_step_bad_input(tmp_path):
    folder = _pair_folder(tmp_path, rig_size=(640, 480))
    with pytest.raises(DataFormatError, match="images are 64x48 but the rig"):
        run_pipeline(_pipeline([{"op": "read_stereo"}], folder), tmp_path / "o")
    with pytest.raises(DataFormatError, match="missing.png: image not found"):
        run_pipeline(
            _pipeline([{"op": "read_stereo", "left": "missing.png"}], folder), tmp_path / "o"
        )
    write_image(folder / "small.png", np.zeros((10, 10), np.uint8))
    with pytest.raises(DataFormatError, match="differ in size"):
        run_pipeline(
            _pipeline([{"op": "read_stereo", "right": "small.png"}], folder), tmp_path / "o"
        )
    with pytest.raises(InputError, match="chessboard was found in both images of 0"):
        run_pipeline(
            _pipeline([{"op": "calibrate_stereo"}], folder_with_pairs(tmp_path)), tmp_path / "o"
        )


def folder_with_pairs(tmp_path):
    folder = tmp_path / "blank"
    folder.mkdir()
    for name in ("left1.png", "right1.png"):
        write_image(folder / name, np.full((48, 64), 100, np.uint8))
    return folder


def test_step_config_errors(tmp_path):
    folder = _pair_folder(tmp_path)
    with pytest.raises(ConfigError, match="num_disparities"):
        _pipeline([{"op": "disparity", "num_disparities": 50}], folder)
    with pytest.raises(ConfigError, match="unknown key"):
        _pipeline([{"op": "horopter", "distance": 2}], folder)
    with pytest.raises(ConfigError, match=r"median_size.*odd number >= 3, got 4"):
        _pipeline([{"op": "horopter", "median_size": 4}], folder)
    with pytest.raises(ConfigError, match="image"):
        _pipeline([{"op": "export_image", "image": "depth"}], folder)


def test_wine_bottle_touch_and_vision_share_the_world_frame(tmp_path, pipelines_dir):
    """The default run puts stereo points on the bottle the fingers traced."""
    import json

    from pointshape.cloud import points_of
    from pointshape.io.clouds import read_cloud
    from pointshape.pipeline import load_pipeline, run_pipeline

    out = tmp_path / "run"
    run_pipeline(load_pipeline(pipelines_dir / "wine_bottle.yaml"), out)
    touch = points_of(read_cloud(out / "points.ply"))
    vision = points_of(read_cloud(out / "stereo.ply"))
    result = json.loads((out / "result.json").read_text())
    assert {r["file"] for r in result["renders"]} >= {"touch_and_vision.png", "trace_iso.png"}
    assert (out / "fingertips_overlay.png").stat().st_size > 0
    # Stereo points near the body cylinder found by touch lie on its surface: both halves
    # of the session are in one world frame.
    body = max(result["primitives"], key=lambda q: q["radius"])
    c, a, r = np.array(body["center"]), np.array(body["axis"]), body["radius"]
    rel = vision - c
    along = rel @ a
    radial = np.linalg.norm(rel - np.outer(along, a), axis=1)
    near = (np.abs(along) < 0.4 * body["height"]) & (radial < r + 0.02)
    assert near.sum() > 500
    assert np.median(np.abs(radial[near] - r)) < 0.003
    assert touch.shape[0] > 1000
