"""Baselines from a run folder's points.ply and stereo.ply, scored by the same scorer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointshape.cloud import to_cloud
from pointshape.errors import DataFormatError
from pointshape.evaluation import run_roi, score_baselines
from pointshape.io.clouds import write_cloud


@pytest.fixture(scope="module")
def can_run(tmp_path_factory, can_truth):
    """Touch: the back half of the can (y > 0) sparsely; stereo: the front half densely
    plus a table plane around it and a far wall, as a stereo cloud would hold them."""
    d = tmp_path_factory.mktemp("baseline_run")
    s = can_truth.samples
    rng = np.random.default_rng(0)
    touch = s[s[:, 1] > 0.0][::20]
    g = np.stack(np.meshgrid(np.arange(0.2, 0.6, 0.003), np.arange(-0.2, 0.2, 0.003)), -1)
    table = np.c_[g.reshape(-1, 2), np.zeros(g.size // 2)]
    table = table[np.hypot(table[:, 0] - 0.4, table[:, 1]) > 0.041]
    wall = np.c_[rng.uniform(0, 1, (500, 1)), np.full((500, 1), 0.5), rng.uniform(0, 1, (500, 1))]
    stereo = np.vstack([s[s[:, 1] < 0.0][::3], table, wall])
    write_cloud(d / "points.ply", to_cloud(touch))
    write_cloud(d / "stereo.ply", to_cloud(stereo))
    return d


def test_baselines_order(can_run, can_truth):
    b = score_baselines(can_run, can_truth)
    touch, stereo, union = b["touch_points"], b["stereo_points"], b["union_points"]
    assert 0.3 < stereo["completeness"] < 0.7
    assert union["completeness"] > max(touch["completeness"], stereo["completeness"])
    assert union["p90_m"] < 1e-5  # every point near the can is on it; the table is left out
    assert b["poisson_union"]["completeness"] > 0.7  # closes the gaps of the sparse touch
    assert b["poisson_union"]["n_triangles"] > 1000
    # the wall (0.5 m away) is outside the ROI: cropped before scoring
    assert stereo["n_points"] < len(np.asarray(can_truth.samples)) + 60000


def test_roi_from_result_json(tmp_path):
    touch = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
    lo, hi, src = run_roi(tmp_path, touch)
    np.testing.assert_allclose(lo, -0.03) and np.testing.assert_allclose(hi, 0.13)
    assert src == "touch box + 3 cm"
    (tmp_path / "result.json").write_text(
        json.dumps({"fusion": {"roi_min": [0, 0, 0], "roi_max": [1, 2, 3]}})
    )
    lo, hi, src = run_roi(tmp_path, touch)
    assert hi.tolist() == [1, 2, 3] and src.startswith("result.json")


def test_roi_uses_labelled_touch_points(tmp_path):
    touch = np.array([[0.0, 0.0, 0.0]] * 10 + [[1.0, 1.0, 1.0]])
    lo, hi, _ = run_roi(tmp_path, touch, np.array([0] * 10 + [-1]))
    np.testing.assert_allclose(hi, 0.03)


def test_missing_clouds_name_the_file(tmp_path, can_truth):
    with pytest.raises(DataFormatError, match="points.ply: needed by --baselines"):
        score_baselines(tmp_path, can_truth)
