"""Tests of the tracker-camera calibration chain, its CLI and its pipeline steps."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pointshape.calibration.marker import project_points
from pointshape.calibration.session import load_session, observe_session
from pointshape.calibration.tracker_camera import (
    calibrate_tracker_camera,
    calibration_summary,
    inlier_error_vs_n,
    reprojection_error_vs_n,
    reprojection_errors,
    transform_error,
)
from pointshape.cli import main
from pointshape.errors import ConfigError, DataFormatError, InputError
from pointshape.io.pairs import Pairs, format_pairs_csv, read_pairs_csv, write_pairs_csv
from pointshape.render.calibration import (
    INDEX_BGR,
    THUMB_BGR,
    fingertip_overlay,
    plot_error_vs_n,
)
from pointshape.sim.marker_session import (
    draw_disc,
    random_workspace_points,
    synthetic_rig,
    write_synthetic_session,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED_SESSION = ROOT / "datasets" / "wine_bottle" / "stereo" / "calibration"

# Done-when tolerances (issue 4), in one place.
MAX_TRANSLATION_M = 0.002
MAX_ROTATION_DEG = 0.5
MAX_REPROJECTION_PX_AT_25 = 1.0

N_POSITIONS = 30


def _truth() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [95.0, -15.0, 30.0], degrees=True).as_matrix()
    T[:3, 3] = [0.12, -0.35, 0.55]
    return T


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory) -> Path:
    """A synthetic session: 30 positions, verged rig, 0.8 mm tracker noise, 0.01 image noise."""
    folder = tmp_path_factory.mktemp("session")
    return write_synthetic_session(
        folder,
        _truth(),
        random_workspace_points(N_POSITIONS, 1),
        rig=synthetic_rig(vergence_deg=6.0),
        random_state=2,
    )


@pytest.fixture(scope="module")
def observed(session_dir):
    session = load_session(session_dir)
    return session, observe_session(session)


def _main(args, capsys):
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# --- the chain on a synthetic session (the Done-when numbers) --------------------------


def test_session_observation(observed):
    session, obs = observed
    assert len(obs.pairs) == N_POSITIONS and not obs.skipped
    assert obs.pairs.tracker.shape == obs.pairs.camera.shape == (N_POSITIONS, 3)
    assert obs.pairs.uv_left.shape == obs.pairs.uv_right.shape == (N_POSITIONS, 2)
    err = np.linalg.norm(obs.pairs.camera - session.marker_truth, axis=1)
    assert err.mean() < 0.0005
    np.testing.assert_allclose(session.tracker2camera_truth, _truth(), atol=1e-12)


def test_done_when_transform_close_to_truth(observed):
    session, obs = observed
    cal = calibrate_tracker_camera(obs.pairs.tracker[:25], obs.pairs.camera[:25])
    err = transform_error(cal.tracker2camera, session.tracker2camera_truth)
    assert err["translation_m"] < MAX_TRANSLATION_M
    assert err["rotation_deg"] < MAX_ROTATION_DEG
    assert np.linalg.det(cal.R) == pytest.approx(1.0)
    # the RMS fit residual is at the level of the 0.8 mm tracker noise
    assert 0.0004 < cal.rms_m < 0.0012


def test_done_when_error_against_n_falls(observed):
    session, obs = observed
    p = obs.pairs
    curve = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_repeats=20,
        reference=session.tracker2camera_truth,
        random_state=0,
    )
    assert curve.n.tolist() == list(range(3, N_POSITIONS + 1))
    assert curve.at(25)["mean_px"] < MAX_REPROJECTION_PX_AT_25
    # falls as in Fig. 12: large with 3 points, near the noise floor with all
    assert curve.at(3)["mean_px"] > curve.at(6)["mean_px"] > curve.at(25)["mean_px"]
    assert curve.at(3)["mean_px"] > 1.4 * curve.at(N_POSITIONS)["mean_px"]
    rho = np.corrcoef(np.argsort(np.argsort(curve.n)), np.argsort(np.argsort(curve.mean_px)))[0, 1]
    assert rho < -0.9
    # and the spread over subsets shrinks, as does the error against the truth
    assert curve.std_px[0] > 5 * curve.std_px[-2]
    assert curve.rotation_deg[0] > curve.rotation_deg[-1]
    assert curve.at(25)["rotation_deg"] < MAX_ROTATION_DEG
    assert curve.at(25)["translation_m"] < MAX_TRANSLATION_M


def test_error_curve_is_seeded_and_held_out(observed):
    session, obs = observed
    p = obs.pairs
    a = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_values=[3, 10],
        n_repeats=5,
        random_state=3,
    )
    b = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_values=[3, 10],
        n_repeats=5,
        random_state=3,
    )
    np.testing.assert_array_equal(a.mean_px, b.mean_px)
    held = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_values=[3, 10, N_POSITIONS],
        n_repeats=20,
        evaluate="held_out",
        random_state=3,
    )
    assert held.evaluate == "held_out"
    assert held.mean_px[0] > held.mean_px[1]
    assert a.rotation_deg is None


def test_error_curve_bad_input(observed):
    session, obs = observed
    p = obs.pairs
    args = (p.tracker, p.camera, p.uv_left, p.uv_right, session.rig)
    with pytest.raises(InputError, match="N values in 3..30"):
        reprojection_error_vs_n(*args, n_values=[2, 5])
    with pytest.raises(InputError, match="evaluate"):
        reprojection_error_vs_n(*args, evaluate="some")
    with pytest.raises(InputError, match="uv_left of shape"):
        reprojection_error_vs_n(p.tracker, p.camera, p.uv_left[:5], p.uv_right, session.rig)
    with pytest.raises(InputError, match="at least 3 pairs"):
        reprojection_error_vs_n(
            p.tracker[:2], p.camera[:2], p.uv_left[:2], p.uv_right[:2], session.rig
        )
    nan_tracker = p.tracker.copy()
    nan_tracker[4, 1] = np.nan
    with pytest.raises(InputError, match=r"NaN or inf in 1 rows \(first: row 4\)"):
        reprojection_error_vs_n(nan_tracker, p.camera, p.uv_left, p.uv_right, session.rig)
    with pytest.raises(InputError, match="as many src as dst"):
        reprojection_error_vs_n(p.tracker, p.camera[:-1], p.uv_left, p.uv_right, session.rig)


def test_reprojection_errors_exact():
    rig = synthetic_rig()
    T = _truth()
    cam = random_workspace_points(10, 5)
    Tinv = np.linalg.inv(T)
    tracker = cam @ Tinv[:3, :3].T + Tinv[:3, 3]
    e = reprojection_errors(
        T, tracker, project_points(cam, rig, "left"), project_points(cam, rig, "right"), rig
    )
    assert e.shape == (10, 2)
    assert e.max() < 1e-9
    # a 1 mm shift along x at depth z moves the left pixel by f * 1e-3 / z
    shifted = T.copy()
    shifted[0, 3] += 0.001
    e = reprojection_errors(
        shifted, tracker, project_points(cam, rig, "left"), project_points(cam, rig, "right"), rig
    )
    np.testing.assert_allclose(e[:, 0], 800.0 * 0.001 / cam[:, 2], rtol=1e-3)


def test_ransac_drops_wrong_pairs(observed):
    session, obs = observed
    p = obs.pairs
    camera = p.camera.copy()
    camera[[2, 11, 20]] += [0.03, -0.02, 0.05]  # three wrong detections
    plain = calibrate_tracker_camera(p.tracker, camera)
    robust = calibrate_tracker_camera(p.tracker, camera, ransac_threshold_m=0.004, random_state=0)
    assert sorted(np.flatnonzero(~robust.inlier_mask)) == [2, 11, 20]
    truth = session.tracker2camera_truth
    assert transform_error(robust.tracker2camera, truth)["translation_m"] < MAX_TRANSLATION_M
    assert (
        transform_error(plain.tracker2camera, truth)["translation_m"]
        > 2 * transform_error(robust.tracker2camera, truth)["translation_m"]
    )
    summary = calibration_summary(
        robust, Pairs(p.tracker, camera, p.uv_left, p.uv_right), session.rig, truth
    )
    assert summary["outliers"] == [2, 11, 20] and summary["n_inliers"] == N_POSITIONS - 3
    assert summary["reprojection"]["mean_px"] < 1.0
    assert summary["truth"]["rotation_deg"] < MAX_ROTATION_DEG


def test_inlier_error_vs_n_uses_the_calibration_inliers(observed):
    """The command and the step share this: the curve over the inlier pairs only."""
    session, obs = observed
    p = obs.pairs
    mask = np.ones(len(p), bool)
    mask[[2, 11, 20]] = False
    curve = inlier_error_vs_n(p, session.rig, mask, n_repeats=3, random_state=0)
    assert curve.n.tolist() == list(range(3, N_POSITIONS - 3 + 1))
    same = reprojection_error_vs_n(
        p.tracker[mask],
        p.camera[mask],
        p.uv_left[mask],
        p.uv_right[mask],
        session.rig,
        n_repeats=3,
        random_state=0,
    )
    np.testing.assert_array_equal(curve.mean_px, same.mean_px)
    table = curve.table()
    assert list(table) == ["n_min", "n_25", "n_all"]
    assert table["n_all"]["n"] == N_POSITIONS - 3 and table["n_min"]["n"] == 3
    short = inlier_error_vs_n(p, session.rig, None, n_max=10, n_repeats=2, random_state=0)
    assert list(short.table()) == ["n_min", "n_10", "n_all"]
    with pytest.raises(InputError, match="n_min 40 > n_max 27"):
        inlier_error_vs_n(p, session.rig, mask, n_min=40)
    with pytest.raises(InputError, match="inlier mask"):
        inlier_error_vs_n(p, session.rig, mask[:5])


def test_calibrate_bad_input():
    with pytest.raises(InputError, match="at least 3"):
        calibrate_tracker_camera(np.zeros((2, 3)), np.zeros((2, 3)))
    line = np.linspace(0, 1, 5)[:, None] * [[1.0, 1.0, 0.0]]
    with pytest.raises(InputError, match="collinear"):
        calibrate_tracker_camera(line, line)


# --- session files ----------------------------------------------------------------------


def test_session_skips_and_reports_a_pair_without_marker(session_dir, tmp_path):
    folder = tmp_path / "s"
    shutil.copytree(session_dir, folder)
    cv2.imwrite(str(folder / "right_004.png"), np.full((480, 640), 12, np.uint8))
    session = load_session(folder)
    obs = observe_session(session)
    assert len(obs.pairs) == N_POSITIONS - 1 and 4 not in obs.index
    assert obs.skipped[0]["index"] == 4 and obs.skipped[0]["line"] == 6
    assert "right image" in obs.skipped[0]["reason"] and "no marker" in obs.skipped[0]["reason"]
    with pytest.raises(InputError, match=r"positions\.csv:6: right image .*no marker found"):
        observe_session(session, on_missing="raise")


def test_session_errors(session_dir, tmp_path):
    with pytest.raises(DataFormatError, match="no such session folder"):
        load_session(tmp_path / "missing")
    folder = tmp_path / "s"
    shutil.copytree(session_dir, folder)
    (folder / "left_007.png").unlink()
    with pytest.raises(DataFormatError, match=r"positions\.csv:9: left image .* does not exist"):
        load_session(folder)
    (folder / "rig.json").unlink()
    with pytest.raises(DataFormatError, match="no rig JSON"):
        load_session(folder)


def test_session_with_too_few_markers(session_dir, tmp_path):
    folder = tmp_path / "s"
    shutil.copytree(session_dir, folder)
    for i in range(N_POSITIONS - 2):
        cv2.imwrite(str(folder / f"left_{i:03d}.png"), np.full((480, 640), 12, np.uint8))
    with pytest.raises(InputError, match="found in only 2 of 30 stereo pairs"):
        observe_session(load_session(folder))


# --- pairs CSV ---------------------------------------------------------------------------

HEADER = "tracker_x,tracker_y,tracker_z,camera_x,camera_y,camera_z\n"
GOOD_ROWS = "0,0,0,1,1,1\n0.1,0,0,1.1,1,1\n0,0.1,0,1,1.1,1\n0,0,0.1,1,1,1.1\n"


def test_pairs_csv_round_trip(tmp_path, observed):
    _, obs = observed
    path = write_pairs_csv(tmp_path / "pairs.csv", obs.pairs)
    back = read_pairs_csv(path)
    np.testing.assert_allclose(back.tracker, obs.pairs.tracker, atol=1e-9)
    np.testing.assert_allclose(back.camera, obs.pairs.camera, atol=1e-9)
    np.testing.assert_allclose(back.uv_left, obs.pairs.uv_left, atol=1e-4)
    assert back.lines.tolist() == list(range(2, N_POSITIONS + 2))
    assert format_pairs_csv(back).startswith(HEADER.strip())


def test_pairs_csv_any_column_order_and_extras(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text(
        "id,camera_z,camera_y,camera_x,tracker_z,tracker_y,tracker_x\n"
        "a,1,1,1,0,0,0\nb,1,1,1.1,0,0,0.1\nc,1,1.1,1,0,0.1,0\n"
    )
    pairs = read_pairs_csv(path)
    np.testing.assert_allclose(pairs.tracker[1], [0.1, 0, 0])
    np.testing.assert_allclose(pairs.camera[2], [1, 1.1, 1])
    assert pairs.uv_left is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            HEADER + "0,0,0,1,1,1\n0.1,0,nan,1.1,1,1\n0,0.1,0,1,1.1,1\n",
            r"p\.csv:3: column tracker_z: expected a finite number, got 'nan'",
        ),
        (
            HEADER + "0,0,0,1,1,1\n0.1,0,0,1.1,1,inf\n0,0.1,0,1,1.1,1\n",
            r"p\.csv:3: column camera_z: expected a finite number",
        ),
        (
            HEADER + "0,0,0,1,1,1\n0.1,0,zero,1.1,1,1\n0,0.1,0,1,1.1,1\n",
            r"p\.csv:3: column tracker_z: expected a number \(metres\), got 'zero'",
        ),
        (
            "tracker_x,tracker_y,camera_x,camera_y,camera_z\n0,0,1,1,1\n",
            r"p\.csv:1: header lacks column\(s\) tracker_z",
        ),
        (GOOD_ROWS, r"p\.csv:1: header lacks column"),
        (HEADER + "0,0,0,1,1,1\n0.1,0,0,1.1,1\n", r"p\.csv:3: expected 6 fields"),
        (HEADER + "0,0,0,1,1,1\n0.1,0,0,1.1,1,1\n", r"p\.csv: expected at least 3 corr"),
        (HEADER, "got 0"),
        ("", "empty file"),
        (HEADER + "0,0,0,1,1,1\n1,1,1,2,2,2\n2,2,2,3,3,3\n", "tracker points are collinear"),
        (HEADER + "0,0,0,1,1,1\n0,0,0,1,1,1\n0,0,0,1,1,1\n", "coincide"),
        (
            "tracker_x,tracker_y,tracker_z,camera_x,camera_y,camera_z,left_u\n"
            "0,0,0,1,1,1,3\n1,0,0,2,1,1,3\n0,1,0,1,2,1,3\n",
            "pixel columns must come as all",
        ),
        ("tracker_x,tracker_x,tracker_y,tracker_z,camera_x,camera_y,camera_z\n", "duplicate"),
    ],
)
def test_pairs_csv_errors(tmp_path, text, match):
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=match):
        read_pairs_csv(path)


def test_pairs_csv_missing_file(tmp_path):
    with pytest.raises(DataFormatError, match="no such file"):
        read_pairs_csv(tmp_path / "none.csv")


def test_pairs_csv_comments_and_blank_lines(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text(HEADER + "# a comment\n\n" + GOOD_ROWS)
    pairs = read_pairs_csv(path)
    assert len(pairs) == 4 and pairs.lines.tolist() == [4, 5, 6, 7]


# --- plots and overlays -------------------------------------------------------------------


def test_plot_error_vs_n(tmp_path, observed):
    session, obs = observed
    p = obs.pairs
    curve = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_values=[3, 5, 10, 30],
        n_repeats=3,
    )
    path = plot_error_vs_n(curve, tmp_path / "curve.png")
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (400, 640, 3)
    assert (img < 128).any()  # something was drawn
    csv_text = curve.to_csv()
    assert csv_text.splitlines()[0] == "n,n_trials,mean_px,std_px,median_px,min_px,max_px"
    assert len(csv_text.splitlines()) == 5
    assert json.loads(json.dumps(curve.to_json()))["rows"][-1]["n"] == 30


def test_fingertip_overlay_colours_and_positions():
    rig = synthetic_rig()
    T = _truth()
    Tinv = np.linalg.inv(T)
    thumb_cam = np.array([[0.0, 0.0, 0.6], [0.05, 0.02, 0.5]])
    index_cam = np.array([[-0.05, -0.03, 0.55], [0.0, 0.0, -0.5]])  # second is behind
    to_tracker = lambda p: p @ Tinv[:3, :3].T + Tinv[:3, 3]  # noqa: E731
    image = np.full((480, 640), 40, np.uint8)
    drawn, counts = fingertip_overlay(
        image, to_tracker(thumb_cam), to_tracker(index_cam), T, rig, radius_px=3
    )
    assert drawn.shape == (480, 640, 3) and drawn.dtype == np.uint8
    assert counts == [2, 1]
    for pts, colour in ((thumb_cam[:2], THUMB_BGR), (index_cam[:1], INDEX_BGR)):
        for u, v in project_points(pts, rig, "left"):
            np.testing.assert_array_equal(drawn[int(round(v)), int(round(u))], colour)
    assert (image == 40).all()  # the input is not drawn on
    with pytest.raises(InputError, match="tracker2camera of shape"):
        fingertip_overlay(image, thumb_cam, index_cam, np.eye(3), rig)


def test_draw_disc_area():
    img = draw_disc(np.zeros((100, 100), np.float32), (50.3, 40.7), 10.0, 1.0)
    assert img.sum() == pytest.approx(np.pi * 100, rel=2e-3)
    ys, xs = np.mgrid[0:100, 0:100]
    assert (img * xs).sum() / img.sum() == pytest.approx(50.3, abs=5e-3)


# --- CLI ------------------------------------------------------------------------------------


def test_cli_session_json(session_dir, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = _main(
        [
            "calibrate",
            "tracker-camera",
            "--session",
            str(session_dir),
            "--out",
            str(out),
            "--json",
            "--repeats",
            "5",
        ],
        capsys,
    )
    assert rc == 0, err
    obj = json.loads(stdout.strip().splitlines()[-1])
    for key in ("R", "t", "tracker2camera", "rms_m", "n_pairs", "n_inliers"):
        assert key in obj
    assert np.asarray(obj["tracker2camera"]).shape == (4, 4)
    assert obj["n_pairs"] == N_POSITIONS
    assert obj["truth"]["translation_m"] < MAX_TRANSLATION_M
    assert obj["error_vs_n"]["n_25"]["mean_px"] < MAX_REPROJECTION_PX_AT_25
    for name in (
        "tracker_camera.json",
        "pairs.csv",
        "error_vs_n.csv",
        "error_vs_n.json",
        "error_vs_n.png",
    ):
        assert (out / name).is_file(), name
    assert json.loads((out / "tracker_camera.json").read_text())["n_pairs"] == N_POSITIONS


def test_cli_pairs_with_and_without_rig(session_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        _main(
            [
                "calibrate",
                "tracker-camera",
                "--session",
                str(session_dir),
                "--out",
                str(out),
                "--repeats",
                "2",
            ],
            capsys,
        )[0]
        == 0
    )
    rc, stdout, err = _main(
        [
            "calibrate",
            "tracker-camera",
            "--pairs",
            str(out / "pairs.csv"),
            "--out",
            str(tmp_path / "o2"),
            "--json",
            "--ransac-threshold-mm",
            "4",
        ],
        capsys,
    )
    assert rc == 0, err
    obj = json.loads(stdout.strip().splitlines()[-1])
    assert obj["n_inliers"] <= obj["n_pairs"] == N_POSITIONS
    assert "reprojection" not in obj and not (tmp_path / "o2" / "error_vs_n.png").exists()
    rc, stdout, _ = _main(
        [
            "calibrate",
            "tracker-camera",
            "--pairs",
            str(out / "pairs.csv"),
            "--rig",
            str(session_dir / "rig.json"),
            "--out",
            str(tmp_path / "o3"),
            "--json",
            "--repeats",
            "2",
        ],
        capsys,
    )
    assert rc == 0
    obj = json.loads(stdout.strip().splitlines()[-1])
    assert obj["reprojection"]["pixels"] == "detected"
    assert obj["reprojection"]["mean_px"] < 1.0
    assert (tmp_path / "o3" / "error_vs_n.png").is_file()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (HEADER + "0,0,0,1,1,1\n0.1,0,nan,1.1,1,1\n0,0.1,0,1,1.1,1\n", r"p\.csv:3: column"),
        ("tracker_x,tracker_y,camera_x\n1,2,3\n", r"p\.csv:1: header lacks"),
        (HEADER + "0,0,0,1,1,1\n1,0,0,2,1,1\n", "at least 3"),
        (HEADER + "0,0,0,1,1,1\n1,0,0,2,1,1\n2,0,0,3,1,1\n3,0,0,4,1,1\n", "collinear"),
    ],
)
def test_cli_bad_pairs_exit_2(tmp_path, capsys, text, match):
    path = tmp_path / "p.csv"
    path.write_text(text)
    rc, stdout, err = _main(
        ["calibrate", "tracker-camera", "--pairs", str(path), "--out", str(tmp_path / "o")], capsys
    )
    assert rc == 2
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    import re

    assert re.search(match, err), err
    assert not (tmp_path / "o").exists()


def test_cli_usage_errors(tmp_path, capsys, session_dir):
    rc, _, err = _main(["calibrate", "tracker-camera"], capsys)
    assert rc == 2 and "exactly one of --pairs" in err
    rc, _, err = _main(["calibrate", "tracker-camera", "--session", str(tmp_path / "x")], capsys)
    assert rc == 2 and "no such session folder" in err
    rc, _, err = _main(
        [
            "calibrate",
            "tracker-camera",
            "--session",
            str(session_dir),
            "--rig",
            str(tmp_path / "r.json"),
        ],
        capsys,
    )
    assert rc == 2 and "r.json" in err


# --- pipeline steps ------------------------------------------------------------------------


def _pipeline(tmp_path: Path, session: Path, extra: str = "") -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(
        f"name: tc\ninput: {session}\nsteps:\n"
        "  - op: detect_markers\n"
        "  - op: calibrate_tracker_camera\n    ransac_threshold_mm: 5\n"
        "  - op: tracker_camera_error_vs_n\n    repeats: 5\n" + extra
    )
    return path


def test_pipeline_steps(tmp_path, session_dir):
    from pointshape.pipeline import load_pipeline, run_pipeline

    report = run_pipeline(load_pipeline(_pipeline(tmp_path, session_dir)), tmp_path / "run")
    tc = report.result["tracker_camera"]
    assert tc["n_detected"] == N_POSITIONS and tc["n_inliers"] == N_POSITIONS
    assert tc["truth"]["translation_m"] < MAX_TRANSLATION_M
    assert tc["truth"]["rotation_deg"] < MAX_ROTATION_DEG
    assert tc["error_vs_n"]["n_25"]["mean_px"] < MAX_REPROJECTION_PX_AT_25
    assert np.asarray(tc["tracker2camera"]).shape == (4, 4)
    for name in (
        "result.json",
        "manifest.json",
        "pairs.csv",
        "tracker_camera.json",
        "error_vs_n.csv",
        "error_vs_n.png",
    ):
        assert (tmp_path / "run" / name).is_file(), name


def test_pipeline_overlay_step_from_cloud(tmp_path, session_dir):
    from pointshape.cloud import to_cloud
    from pointshape.pipeline.context import RunContext
    from pointshape.pipeline.steps.tracker_camera import (
        CalibrateTrackerCameraParams,
        DetectMarkersParams,
        FingertipOverlayParams,
        calibrate_tracker_camera_step,
        detect_markers,
        fingertip_overlay_step,
    )

    out = tmp_path / "run"
    out.mkdir()
    ctx = RunContext(base_dir=tmp_path, out_dir=out, input_path=session_dir)
    ctx.step = "0:detect_markers"
    detect_markers(ctx, DetectMarkersParams())
    ctx.step = "1:calibrate_tracker_camera"
    calibrate_tracker_camera_step(ctx, CalibrateTrackerCameraParams())
    # a "recording" in the world frame: tracker2world is a shift of 1 m
    t2w = np.eye(4)
    t2w[:3, 3] = [1.0, 0.0, 0.0]
    ctx.frames.add("tracker", "world", t2w)
    cam = random_workspace_points(40, 9)
    Tinv = np.linalg.inv(_truth())
    tracker = cam @ Tinv[:3, :3].T + Tinv[:3, 3]
    station = np.r_[np.ones(20), 2 * np.ones(20)].astype(np.int32)
    ctx.put_cloud("points", to_cloud(tracker + t2w[:3, 3], station=station), "world")
    cv2.imwrite(str(tmp_path / "left.png"), np.full((480, 640, 3), 30, np.uint8))
    ctx.step = "2:fingertip_overlay"
    fingertip_overlay_step(ctx, FingertipOverlayParams(image="left.png", cloud="points"))
    img = cv2.imread(str(out / "fingertips_overlay.png"))
    assert ctx.result["tracker_camera"]["overlay"]["thumb_points_drawn"] == 20
    assert ctx.result["tracker_camera"]["overlay"]["index_points_drawn"] == 20
    u, v = project_points(cam[:1], synthetic_rig(vergence_deg=6.0), "left")[0]
    assert tuple(img[int(round(v)), int(round(u))]) == THUMB_BGR
    with pytest.raises(ConfigError, match="exactly one of 'cloud' or 'recording'"):
        fingertip_overlay_step(ctx, FingertipOverlayParams(image="left.png"))


def test_pipeline_config_errors(tmp_path, session_dir):
    from pointshape.pipeline import load_pipeline, run_pipeline

    bad = _pipeline(tmp_path, session_dir, "  - op: tracker_camera_error_vs_n\n    repeats: 0\n")
    with pytest.raises(ConfigError, match="repeats"):
        load_pipeline(bad)
    path = tmp_path / "q.yaml"
    path.write_text("name: q\nsteps:\n  - op: calibrate_tracker_camera\n")
    with pytest.raises(ConfigError, match="needs cloud 'markers'"):
        run_pipeline(load_pipeline(path), tmp_path / "run2")


def test_shipped_pipeline_is_valid():
    from pointshape.pipeline import load_pipeline

    pipe = load_pipeline(ROOT / "pipelines" / "tracker_camera_calibration.yaml")
    assert [s.op for s in pipe.steps][:3] == [
        "detect_markers",
        "calibrate_tracker_camera",
        "tracker_camera_error_vs_n",
    ]


# --- the shipped simulated session (datasets/wine_bottle/stereo): the main Done-when test ---


@pytest.fixture(scope="module")
def shipped():
    if not SHIPPED_SESSION.is_dir():
        pytest.skip("datasets/wine_bottle/stereo/calibration is missing")
    session = load_session(SHIPPED_SESSION)
    return session, observe_session(session)


def test_done_when_on_the_shipped_session(shipped):
    session, obs = shipped
    p = obs.pairs
    assert len(p) == len(session.left) >= 25 and not obs.skipped
    # every marker found to a fraction of a pixel of its true projection
    assert np.abs(p.uv_left - project_points(session.marker_truth, session.rig, "left")).max() < 0.5
    cal = calibrate_tracker_camera(p.tracker, p.camera)
    err = transform_error(cal.tracker2camera, session.tracker2camera_truth)
    assert err["translation_m"] < MAX_TRANSLATION_M
    assert err["rotation_deg"] < MAX_ROTATION_DEG
    curve = reprojection_error_vs_n(
        p.tracker,
        p.camera,
        p.uv_left,
        p.uv_right,
        session.rig,
        n_repeats=20,
        reference=session.tracker2camera_truth,
        random_state=0,
    )
    assert curve.at(25)["mean_px"] < MAX_REPROJECTION_PX_AT_25
    # falls as in Fig. 12
    assert curve.at(3)["mean_px"] > curve.at(8)["mean_px"] > curve.at(25)["mean_px"]
    assert curve.at(3)["mean_px"] > 1.4 * curve.at(25)["mean_px"]
    ranks = np.argsort(np.argsort(curve.mean_px))
    assert np.corrcoef(np.arange(curve.n.size), ranks)[0, 1] < -0.9
    assert curve.rotation_deg[0] > 3 * curve.rotation_deg[-1]


def test_shipped_pipeline_runs(tmp_path):
    from pointshape.pipeline import load_pipeline, run_pipeline

    if not SHIPPED_SESSION.is_dir():
        pytest.skip("datasets/wine_bottle/stereo/calibration is missing")
    pipe = load_pipeline(ROOT / "pipelines" / "tracker_camera_calibration.yaml")
    report = run_pipeline(pipe, tmp_path / "run")
    tc = report.result["tracker_camera"]
    assert tc["n_detected"] == 25 and tc["n_inliers"] == 25
    assert tc["truth"]["translation_m"] < MAX_TRANSLATION_M
    assert tc["truth"]["rotation_deg"] < MAX_ROTATION_DEG
    assert tc["error_vs_n"]["n_25"]["mean_px"] < MAX_REPROJECTION_PX_AT_25
    assert tc["error_vs_n"]["n_min"]["mean_px"] > tc["error_vs_n"]["n_25"]["mean_px"]
    overlay = tc["overlay"]
    assert overlay["thumb_points_drawn"] > 800 and overlay["index_points_drawn"] > 800
    img = cv2.imread(str(tmp_path / "run" / "fingertips_overlay.png"))
    red = (img[:, :, 2] > 200) & (img[:, :, 1] < 60) & (img[:, :, 0] < 60)
    blue = (img[:, :, 0] > 200) & (img[:, :, 1] < 60) & (img[:, :, 2] < 60)
    assert red.sum() > 500 and blue.sum() > 500
    # the traces lie on the bottle (image columns ~325-415): 80% of the coloured pixels
    _, xs = np.nonzero(red | blue)
    assert np.percentile(xs, 10) > 300 and np.percentile(xs, 90) < 440
    for name in (
        "result.json",
        "tracker_camera.json",
        "pairs.csv",
        "error_vs_n.csv",
        "error_vs_n.png",
        "fingertips_overlay.png",
    ):
        assert (tmp_path / "run" / name).is_file()


def test_overlay_step_falls_back_to_the_rig_transform(tmp_path, session_dir):
    from pointshape.cloud import to_cloud
    from pointshape.pipeline.context import RunContext
    from pointshape.pipeline.steps.tracker_camera import (
        FingertipOverlayParams,
        fingertip_overlay_step,
    )

    out = tmp_path / "run"
    out.mkdir()
    ctx = RunContext(base_dir=tmp_path, out_dir=out)
    cam = random_workspace_points(10, 4)
    Tinv = np.linalg.inv(_truth())
    ctx.put_cloud(
        "points",
        to_cloud(cam @ Tinv[:3, :3].T + Tinv[:3, 3], station=np.full(10, 2, np.int32)),
        "tracker",
    )
    cv2.imwrite(str(tmp_path / "left.png"), np.full((480, 640), 30, np.uint8))
    fingertip_overlay_step(
        ctx,
        FingertipOverlayParams(image="left.png", cloud="points", rig=str(session_dir / "rig.json")),
    )
    overlay = ctx.result["tracker_camera"]["overlay"]
    assert overlay["tracker2camera"] == "rig" and overlay["index_points_drawn"] == 10
    img = cv2.imread(str(out / "fingertips_overlay.png"))
    u, v = project_points(cam[:1], synthetic_rig(vergence_deg=6.0), "left")[0]
    assert tuple(img[int(round(v)), int(round(u))]) == INDEX_BGR


def test_noise_free_shipped_pairs_give_the_exact_transform():
    path = SHIPPED_SESSION / "pairs_truth.csv"
    if not path.is_file():
        pytest.skip("datasets/wine_bottle/stereo/calibration is missing")
    pairs = read_pairs_csv(path)
    session = load_session(SHIPPED_SESSION)
    cal = calibrate_tracker_camera(pairs.tracker, pairs.camera)
    np.testing.assert_allclose(cal.tracker2camera, session.tracker2camera_truth, atol=1e-7)
    assert cal.rms_m < 1e-8
