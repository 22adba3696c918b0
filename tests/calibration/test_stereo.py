"""Chessboard stereo calibration on the real OpenCV sample pairs (Bouguet's 30 mm board)."""

from __future__ import annotations

import json
import math
import shutil

import cv2
import numpy as np
import pytest

from pointshape.calibration import (
    board_points,
    calibrate_stereo,
    find_chessboard,
    read_rig_json,
)
from pointshape.cli import main
from pointshape.errors import DataFormatError, InputError
from pointshape.io.images import find_stereo_pairs, read_image, write_image

# Reference numbers (datasets/opencv_samples/SOURCE.md): Bouguet's stereo result for these
# pairs, and the task's limits.
BOUGUET_BASELINE_M = 0.099802
BOUGUET_FX_LEFT = 533.5
BOUGUET_CC_LEFT = (341.604, 235.193)
MAX_RMS_PX = 0.65
REL_TOL = 0.01


@pytest.fixture(scope="module")
def sample_dir():
    from pathlib import Path

    return Path(__file__).resolve().parents[2] / "datasets" / "opencv_samples"


@pytest.fixture(scope="module")
def calib(sample_dir):
    pairs, _ = find_stereo_pairs(sample_dir)
    return calibrate_stereo(pairs, board=(9, 6), square=0.030)


def test_board_points_known_answer():
    pts = board_points((3, 2), 0.5)
    np.testing.assert_allclose(
        pts, [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [0, 0.5, 0], [0.5, 0.5, 0], [1, 0.5, 0]]
    )
    with pytest.raises(InputError, match="square"):
        board_points((9, 6), -1.0)
    with pytest.raises(InputError, match="board"):
        board_points((1, 6), 0.03)


def test_find_chessboard(sample_dir):
    corners = find_chessboard(read_image(sample_dir / "left01.jpg"), (9, 6))
    assert corners.shape == (54, 2) and corners.dtype == np.float32
    assert (corners > 0).all() and (corners[:, 0] < 640).all() and (corners[:, 1] < 480).all()
    assert find_chessboard(np.full((480, 640), 128, np.uint8), (9, 6)) is None
    with pytest.raises(InputError, match="8-bit"):
        find_chessboard(np.zeros((10, 10), np.float32))


def test_real_pairs_meet_bouguet(calib):
    assert calib.views_used == [
        f"left{i:02d}.jpg" for i in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)
    ]
    assert calib.views_skipped == []
    assert calib.rms_px <= MAX_RMS_PX
    assert abs(calib.baseline_m - BOUGUET_BASELINE_M) <= REL_TOL * BOUGUET_BASELINE_M
    assert abs(calib.K_left[0, 0] - BOUGUET_FX_LEFT) <= REL_TOL * BOUGUET_FX_LEFT
    assert np.hypot(*(calib.K_left[:2, 2] - BOUGUET_CC_LEFT)) < 3.0
    # right camera to the right of the left one: T = [-99.8, 1.1, 0.05] mm (Bouguet)
    assert calib.T[0] < 0 and abs(calib.T[1]) < 0.003 and abs(calib.T[2]) < 0.003
    angle = math.degrees(np.arccos((np.trace(calib.R) - 1) / 2))
    assert angle < 1.0  # Bouguet om = [0.0067, 0.0045, -0.0035] rad, 0.5 deg


def test_per_view_errors(calib):
    assert calib.per_view_rms_px.shape == (13, 2)
    assert (calib.per_view_rms_px > 0).all()
    # OpenCV's own reference calibration (left_intrinsics.yml) has left02 as its worst view
    worst = int(np.argmax(calib.per_view_rms_px[:, 0]))
    assert calib.views_used[worst] == "left02.jpg"
    summary = calib.summary()
    assert len(summary["per_view_rms_px"]) == 13


def test_rectification_is_valid(calib):
    assert calib.rectified_y_error_px < 0.5
    assert calib.epipolar_error_px < 0.5
    r = calib.rectification
    assert r.P1[0, 0] == pytest.approx(r.P2[0, 0])
    assert r.baseline_m == pytest.approx(calib.baseline_m, rel=1e-6)


def test_save_filestorage_and_json(calib, tmp_path):
    paths = calib.save(tmp_path)
    fs = cv2.FileStorage(str(paths["yaml"]), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("K_left").mat(), calib.K_left)
    np.testing.assert_allclose(fs.getNode("T").mat().ravel(), calib.T)
    assert fs.getNode("rms").real() == pytest.approx(calib.rms_px)
    fs.release()
    data = json.loads(paths["json"].read_text())
    for key in (
        "rms_px",
        "baseline_m",
        "K_left",
        "K_right",
        "dist_left",
        "dist_right",
        "R",
        "T",
        "per_view_rms_px",
        "views_used",
        "views_skipped",
        "Q",
    ):
        assert key in data
    rig = read_rig_json(paths["json"])
    np.testing.assert_allclose(rig.K_left, calib.K_left)
    np.testing.assert_allclose(rig.Q, calib.rectification.Q)


def test_view_without_board_is_skipped(sample_dir, tmp_path):
    pairs, _ = find_stereo_pairs(sample_dir)
    blank = write_image(tmp_path / "blank.png", np.full((480, 640), 200, np.uint8))
    mixed = [*pairs[:6], (pairs[6][0], blank)]
    calib = calibrate_stereo(mixed, names=[f"v{i}" for i in range(7)])
    assert calib.views_used == [f"v{i}" for i in range(6)]
    assert calib.views_skipped == [{"view": "v6", "reason": "9x6 board not found in right"}]


def test_no_board_in_any_view(tmp_path):
    blank = np.full((480, 640), 200, np.uint8)
    with pytest.raises(InputError, match=r"found in both images of 0 of 2 pairs.*--board"):
        calibrate_stereo([(blank, blank), (blank, blank)])
    with pytest.raises(InputError, match="no image pairs"):
        calibrate_stereo([])


def test_too_few_views_without_a_skipped_one(sample_dir):
    # every view found, just too few: the message says so and lists no empty 'skipped:'
    pairs, _ = find_stereo_pairs(sample_dir)
    with pytest.raises(InputError, match=r"1 of 1 pairs, need at least 3; add views$"):
        calibrate_stereo(pairs[:1])


def test_bad_images(sample_dir, tmp_path):
    small = write_image(tmp_path / "small.png", np.zeros((240, 320), np.uint8))
    with pytest.raises(DataFormatError, match="same size"):
        calibrate_stereo([(sample_dir / "left01.jpg", small)])
    with pytest.raises(DataFormatError, match="not found"):
        calibrate_stereo([(sample_dir / "left01.jpg", tmp_path / "missing.jpg")])
    with pytest.raises(InputError, match="8-bit"):
        calibrate_stereo([(np.zeros((4, 4)), np.zeros((4, 4)))])


# --- CLI ------------------------------------------------------------------------------------


def test_cli_calibrate_stereo_json(sample_dir, tmp_path, capsys):
    out = tmp_path / "calib"
    code = main(
        [
            "calibrate",
            "stereo",
            str(sample_dir),
            "--board",
            "9x6",
            "--square",
            "0.030",
            "--out",
            str(out),
            "--json",
        ]
    )
    captured = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    data = json.loads(captured[-1])
    for key in (
        "rms_px",
        "baseline_m",
        "K_left",
        "K_right",
        "dist_left",
        "dist_right",
        "R",
        "T",
        "per_view_rms_px",
        "views_used",
        "views_skipped",
    ):
        assert key in data, key
    assert data["rms_px"] <= MAX_RMS_PX
    assert abs(data["baseline_m"] - BOUGUET_BASELINE_M) <= REL_TOL * BOUGUET_BASELINE_M
    assert len(data["views_used"]) == 13
    for name in ("stereo_calibration.yml", "stereo_calibration.json", "rectified_pair.png"):
        assert (out / name).is_file()
    assert read_image(out / "rectified_pair.png").shape == (480, 1280, 3)


def test_cli_bad_input_exit_2(tmp_path, capsys, sample_dir):
    assert main(["calibrate", "stereo", str(tmp_path / "missing")]) == 2
    assert "expected a folder" in capsys.readouterr().err
    assert main(["calibrate", "stereo", str(tmp_path)]) == 2
    assert "no stereo pairs found" in capsys.readouterr().err
    blank = tmp_path / "blank"
    blank.mkdir()
    for name in ("left01.png", "right01.png", "left02.png", "right02.png"):
        write_image(blank / name, np.full((120, 160), 90, np.uint8))
    assert main(["calibrate", "stereo", str(blank), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: the 9x6 chessboard was found in both images of 0 of 2")
    assert not (tmp_path / "o").exists()
    assert main(["calibrate", "stereo", str(blank), "--board", "9"]) == 2
    assert "COLUMNSxROWS" in capsys.readouterr().err
    # unreadable image among the pairs
    broken = tmp_path / "broken"
    shutil.copytree(blank, broken)
    (broken / "right02.png").write_bytes(b"garbage")
    assert main(["calibrate", "stereo", str(broken)]) == 2
    assert "right02.png: cannot decode" in capsys.readouterr().err
