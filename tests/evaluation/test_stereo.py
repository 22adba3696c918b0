"""Per-pixel stereo errors against a simulated pair's depth truth (the flat-top study)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointshape.cli import main
from pointshape.errors import DataFormatError
from pointshape.evaluation import evaluate_pair, load_truth, stereo_depth_errors

PAIR = "datasets/mug_session/stereo/mug"
TRUTH = "datasets/mug_session/truth.json"


@pytest.fixture(scope="module")
def mug():
    rig = json.loads(open(f"{PAIR}/rig.json").read())
    depth = np.load(f"{PAIR}/depth.npy")
    K = np.array(rig["K_left"])
    gt = K[0, 0] * rig["baseline_m"] / depth
    return load_truth(TRUTH), depth, gt, K, np.array(rig["camera_left2world"]), rig["baseline_m"]


def test_the_truth_has_no_error(mug):
    truth, depth, gt, K, c2w, b = mug
    r = stereo_depth_errors(gt, depth, K, c2w, b, truth)
    for name in ("lid", "lid_rim", "side", "table"):
        assert r[name]["n_pixels"] > 200, name
        assert abs(r[name]["z_error_m"]["median"]) < 1e-9
        assert r[name]["share_over_3mm"] == 0.0 and r[name]["share_lost_to_background"] == 0.0
    assert r["lid"]["gradient_px_per_row"] > 0.3  # the top recedes up the image


def test_a_disparity_too_small_puts_points_behind_and_low(mug):
    truth, depth, gt, K, c2w, b = mug
    r = stereo_depth_errors(gt - 0.5, depth, K, c2w, b, truth)
    assert r["lid"]["disparity_error_px"] == pytest.approx(-0.5)
    assert r["lid"]["z_error_m"]["p90"] < 0  # further along rays that descend: lower
    far = np.where(np.isfinite(gt), 1.0, np.nan)  # disparity 1 px: metres behind
    r = stereo_depth_errors(far, depth, K, c2w, b, truth)
    assert r["lid"]["share_lost_to_background"] == 1.0


def test_sgbm_3way_lags_a_row_fraction_and_hh_does_not():
    """The finding of docs/simulator.md: 3-way SGBM's single top-down path biases the lid's
    disparity low; on the images turned upside down the bias turns; 8 paths remove most."""
    truth = load_truth(TRUTH)
    raw = evaluate_pair(PAIR, truth, "sgbm-raw")["lid"]["disparity_error_px"]
    flipped = evaluate_pair(PAIR, truth, "sgbm-raw-flipped")["lid"]["disparity_error_px"]
    hh = evaluate_pair(PAIR, truth, "sgbm-raw-hh")["lid"]["disparity_error_px"]
    assert raw < -0.08 and flipped > 0.08 and abs(hh) < 0.6 * abs(raw)


def test_compute_disparity_with_8_paths_centres_the_lid_and_the_table():
    """``sgbm_paths=8`` (the ``disparity`` step's option) is the post-processed matcher on
    OpenCV's 8-path mode: the lid's and the table's slant lag goes (docs/simulator.md)."""
    truth = load_truth(TRUTH)
    three, eight = evaluate_pair(PAIR, truth, "sgbm"), evaluate_pair(PAIR, truth, "sgbm-8")
    for region in ("lid", "table"):
        assert three[region]["disparity_error_px"] < -0.08, region
        assert abs(eight[region]["disparity_error_px"]) < 0.5 * abs(
            three[region]["disparity_error_px"]
        ), region


def test_cli_and_errors(tmp_path, capsys):
    assert main(["evaluate", "stereo-depth", PAIR, TRUTH]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[2].split()[0] == "lid"
    with pytest.raises(DataFormatError, match="left.png: not found"):
        evaluate_pair(tmp_path, load_truth(TRUTH))
    assert main(["evaluate", "stereo-depth", PAIR, TRUTH, "--matcher", "nope"]) == 2
    capsys.readouterr()
