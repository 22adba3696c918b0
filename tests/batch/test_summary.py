"""Summary rows: results from the run folder, truth matching, fusion scores, the CSV."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

from pointshape.batch import Session, match_truth, session_row, summary_csv
from pointshape.batch.summary import CSV_COLUMNS, fusion_scores

DATASETS = Path(__file__).resolve().parents[2] / "datasets"

TRUTH = {
    "object": "ball_on_post",
    "primitives": [
        {"type": "sphere", "name": "ball", "center": [0.4, 0.0, 0.188], "radius": 0.04},
        {"type": "cylinder", "name": "post", "center": [0.4, 0.0, 0.075],
         "axis": [0.0, 0.0, 1.0], "radius": 0.01, "height": 0.15},
    ],
}  # fmt: skip

ESTIMATES = [
    {"type": "cylinder", "center": [0.401, 0.0, 0.07], "axis": [0, 0, 1], "radius": 0.011,
     "posterior": {"sphere": 0.1, "cylinder": 0.9, "plane": 0.0}},
    {"type": "sphere", "center": [0.4, 0.001, 0.19], "radius": 0.0395,
     "posterior": {"sphere": 0.8, "cylinder": 0.2, "plane": 0.0}},
    {"type": "sphere", "center": [0.9, 0.0, 0.0], "radius": 0.2, "posterior": {}},
]  # fmt: skip


def test_match_truth_pairs_each_true_primitive_with_the_nearest_of_its_type():
    matches = match_truth(ESTIMATES, TRUTH)
    assert [m["name"] for m in matches] == ["ball", "post"]
    assert matches[0]["radius_error"] == pytest.approx(-0.0005)
    assert matches[1]["radius_error"] == pytest.approx(0.001)
    assert matches[1]["center_error"] == pytest.approx(np.hypot(0.001, 0.005))


def test_match_truth_without_an_estimate_of_the_type():
    assert match_truth([ESTIMATES[0]], {"primitives": TRUTH["primitives"][:1]}) == []


def _run_folder(tmp_path, result: dict):
    session_dir = tmp_path / "session"
    session_dir.mkdir()
    (session_dir / "recording.txt").write_text("x\n")
    # the simulator's truth of the same ball on a post (TRUTH is its primitives)
    (session_dir / "truth.json").write_text(
        (DATASETS / "objects/ball_on_post/truth.json").read_text()
    )
    out = tmp_path / "out"
    run = out / "run1"
    run.mkdir(parents=True)
    (run / "result.json").write_text(json.dumps(result))
    return Session(input=session_dir / "recording.txt", name="run1"), out, run


def _sphere_mesh(path, radius: float, center) -> None:
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=radius, resolution=20)
    mesh.translate(center)
    o3d.io.write_triangle_mesh(str(path), mesh)


def test_session_row_from_the_run_folder(tmp_path):
    session, out, _ = _run_folder(
        tmp_path, {"n_points": 1800, "n_outliers": 90, "primitives": ESTIMATES[:2]}
    )
    row = session_row(session, {"status": "ok", "error": "", "seconds": 1.5}, out)
    assert (row["points"], row["outliers"], row["object"]) == (1800, 90, "ball_on_post")
    assert [p["type"] for p in row["primitives"]] == ["cylinder", "sphere"]
    assert row["primitives"][0]["posterior"]["cylinder"] == 0.9
    assert len(row["truth_matches"]) == 2 and row["fusion"] is None


def test_failed_session_row_has_no_results(tmp_path):
    session, out, _ = _run_folder(tmp_path, {"n_points": 1})
    row = session_row(session, {"status": "error", "error": "bad", "seconds": 0.1}, out)
    assert row["points"] is None and row["error"] == "bad" and row["primitives"] == []


BALL_TRUTH = DATASETS / "objects" / "ball" / "truth.json"  # a sphere r 60 mm at (0.4, 0, 0.06)


def test_fusion_scores_of_a_synthetic_fused_mesh(tmp_path):
    """A sphere mesh 2 mm outside the true ball: complete at 3 mm, ~2 mm from the surface."""
    _sphere_mesh(tmp_path / "fused_mesh.ply", 0.062, [0.4, 0.0, 0.06])
    scores = fusion_scores(tmp_path, BALL_TRUTH)
    assert scores["completeness"] > 0.95
    assert scores["median_m"] == pytest.approx(0.002, abs=5e-4)  # faceted: flats lie inside
    assert scores["within_3mm"] > 0.95


def test_fusion_scores_of_a_mesh_far_off_are_low(tmp_path):
    _sphere_mesh(tmp_path / "fused_mesh.ply", 0.07, [0.4, 0.0, 0.06])  # 10 mm outside
    scores = fusion_scores(tmp_path, BALL_TRUTH)
    assert scores["completeness"] < 0.05 and scores["median_m"] > 0.009


def test_fusion_scores_need_a_mesh_and_a_truth(tmp_path):
    assert fusion_scores(tmp_path, BALL_TRUTH) == {}
    _sphere_mesh(tmp_path / "fused_mesh.ply", 0.06, [0.4, 0.0, 0.06])
    assert fusion_scores(tmp_path, tmp_path / "no_truth.json") == {}


def test_fusion_row_and_csv_columns(tmp_path):
    fusion = {"voxel_size_m": 0.004, "fused": {"n_observed": 10, "n_occupied": 4}, "seconds": 2.0}
    session, out, run = _run_folder(
        tmp_path, {"n_points": 1800, "n_outliers": 1, "primitives": ESTIMATES[:2], "fusion": fusion}
    )
    _sphere_mesh(run / "fused_mesh.ply", 0.041, [0.4, 0.0, 0.188])
    row = session_row(session, {"status": "ok", "error": "", "seconds": 3.0}, out)
    assert row["fusion"]["fused"]["n_occupied"] == 4
    assert row["fusion"]["scores"]["median_m"] < 0.0015  # 1 mm outside the true ball
    records = list(csv.DictReader(io.StringIO(summary_csv([row]))))
    rec = records[0]
    assert list(rec)[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)
    assert rec["fusion.fused.n_occupied"] == "4" and rec["fusion.voxel_size_m"] == "0.004"
    assert rec["primitive_types"] == "cylinder;sphere" and rec["radii_m"] == "0.011;0.0395"
    assert rec["axes"] == "0 0 1;" and rec["truth_radii_m"] == "0.04;0.01"
    assert rec["posteriors"].split(";")[0] == "sphere:0.1000,cylinder:0.9000,plane:0.0000"
