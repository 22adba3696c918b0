"""`pointshape evaluate reconstruction`: a run folder's maps against the truth."""

from __future__ import annotations

import copy
import json

import numpy as np
import open3d as o3d
import pytest

from pointshape.cli import main
from pointshape.errors import DataFormatError
from pointshape.evaluation import evaluate_run, load_truth, read_mesh_file, read_occupancy

TRUTH = "datasets/wine_bottle/truth.json"


@pytest.fixture(scope="module")
def bottle_truth():
    return load_truth(TRUTH)


def _write_grid(path, truth, size=0.004, flip=False):
    lo, hi = truth.bounds
    origin = lo - 0.02
    n = np.ceil((hi + 0.02 - origin) / size).astype(int)
    ijk = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    c = origin + (ijk + 0.5) * size
    solid = truth.inside(c) ^ flip
    np.savez(
        path,
        origin=origin,
        voxel_size=np.float64(size),
        ijk=ijk.astype(np.int32),
        log_odds=np.where(solid, 30.0, -30.0).astype(np.float32),
    )


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, bottle_truth):
    d = tmp_path_factory.mktemp("run")
    o3d.io.write_triangle_mesh(str(d / "fused_mesh.ply"), bottle_truth.mesh)
    shifted = copy.deepcopy(bottle_truth.mesh)
    shifted.translate([0.005, 0.0, 0.0])
    o3d.io.write_triangle_mesh(str(d / "tactile_mesh.ply"), shifted)
    _write_grid(d / "fused_occupancy.npz", bottle_truth)
    _write_grid(d / "stereo_occupancy.npz", bottle_truth, flip=True)
    return d


def test_evaluate_run_scores_each_map(run_dir, bottle_truth):
    r = evaluate_run(run_dir, bottle_truth)
    assert sorted(r["maps"]) == ["fused", "stereo", "tactile"]
    fused = r["maps"]["fused"]
    assert fused["mesh"]["completeness"] == 1.0 and fused["mesh"]["p90_m"] < 1e-5
    assert fused["mesh"]["completeness_by_part"] == {"body": 1.0, "shoulder": 1.0, "neck": 1.0}
    assert fused["occupancy"]["brier"] == pytest.approx(0.0, abs=1e-12)
    assert r["maps"]["stereo"]["occupancy"]["brier"] == pytest.approx(1.0)
    assert "mesh" not in r["maps"]["stereo"]
    assert r["maps"]["tactile"]["mesh"]["completeness"] < 0.9


def test_cli_table_and_json(run_dir, capsys):
    code = main(["evaluate", "reconstruction", str(run_dir), TRUTH, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.strip().splitlines()
    assert lines[1].split()[:3] == ["map", "complete", "median_mm"]
    fused = next(ln for ln in lines if ln.startswith("fused"))
    assert fused.split()[1] == "1.000"
    report = json.loads(lines[-1])
    assert report["maps"]["fused"]["mesh"]["completeness"] == 1.0


def test_empty_mesh_file_is_an_empty_map(tmp_path, bottle_truth):
    # Open3D refuses to write a mesh without vertices; a PLY with an empty vertex list is valid
    (tmp_path / "stereo_mesh.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"
    )
    r = evaluate_run(tmp_path, bottle_truth)
    assert r["maps"]["stereo"]["mesh"]["completeness"] == 0.0


def _cli_error(capsys, *args):
    code = main(["evaluate", "reconstruction", *map(str, args)])
    _, err = capsys.readouterr()
    return code, err


def test_missing_run_folder(tmp_path, capsys):
    code, err = _cli_error(capsys, tmp_path / "nope", TRUTH)
    assert code == 2 and "nope: run folder not found" in err


def test_folder_without_maps(tmp_path, capsys):
    code, err = _cli_error(capsys, tmp_path, TRUTH)
    assert code == 2 and "no reconstruction in the folder" in err and str(tmp_path) in err


def test_missing_truth(run_dir, tmp_path, capsys):
    code, err = _cli_error(capsys, run_dir, tmp_path / "truth.json")
    assert code == 2 and "truth.json: truth file not found" in err


def test_malformed_truth(run_dir, tmp_path, capsys):
    bad = tmp_path / "truth.json"
    bad.write_text('{"primitives": [{"type": "sphere", "center": [0, 0, 0], "radius": -1}]}')
    code, err = _cli_error(capsys, run_dir, bad)
    assert code == 2 and str(bad) in err and "primitives.0.radius" in err


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"origin": np.zeros(3)}, "missing key"),
        (
            {
                "origin": np.zeros(2),
                "voxel_size": 0.002,
                "ijk": np.zeros((4, 3), np.int32),
                "log_odds": np.zeros(4, np.float32),
            },
            "origin: expected 3 numbers",
        ),
        (
            {
                "origin": np.zeros(3),
                "voxel_size": -0.002,
                "ijk": np.zeros((4, 3), np.int32),
                "log_odds": np.zeros(4, np.float32),
            },
            "voxel_size: expected a positive",
        ),
        (
            {
                "origin": np.zeros(3),
                "voxel_size": 0.002,
                "ijk": np.zeros((4, 3), np.float32),
                "log_odds": np.zeros(4, np.float32),
            },
            "ijk: expected integers",
        ),
        (
            {
                "origin": np.zeros(3),
                "voxel_size": 0.002,
                "ijk": np.zeros((4, 3), np.int32),
                "log_odds": np.zeros(5, np.float32),
            },
            "ijk has 4 rows but log_odds 5",
        ),
        (
            {
                "origin": np.zeros(3),
                "voxel_size": 0.002,
                "ijk": np.zeros((1, 3), np.int32),
                "log_odds": np.array([np.nan], np.float32),
            },
            "NaN or inf",
        ),
    ],
)
def test_malformed_occupancy(tmp_path, arrays, message):
    path = tmp_path / "fused_occupancy.npz"
    np.savez(path, **arrays)
    with pytest.raises(DataFormatError, match=message) as exc:
        read_occupancy(path)
    assert str(path) in str(exc.value)


def test_occupancy_not_an_npz(tmp_path, capsys):
    (tmp_path / "fused_occupancy.npz").write_text("hello")
    code, err = _cli_error(capsys, tmp_path, TRUTH)
    assert code == 2 and "fused_occupancy.npz: not a readable .npz" in err


def test_malformed_meshes(tmp_path, bottle_truth):
    bad = tmp_path / "a.ply"
    bad.write_text("this is not a mesh")
    with pytest.raises(DataFormatError, match="not a PLY file"):
        read_mesh_file(bad)
    with pytest.raises(DataFormatError, match="mesh file not found"):
        read_mesh_file(tmp_path / "none.ply")
    good = tmp_path / "g.ply"
    o3d.io.write_triangle_mesh(str(good), bottle_truth.mesh)
    data = good.read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFormatError, match="truncated"):
        read_mesh_file(cut)
    pts = tmp_path / "points.ply"
    o3d.io.write_point_cloud(
        str(pts), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.eye(3)))
    )
    with pytest.raises(DataFormatError, match="no triangle"):
        read_mesh_file(pts)
    mm = copy.deepcopy(bottle_truth.mesh)
    mm.scale(1000.0, center=np.zeros(3))
    o3d.io.write_triangle_mesh(str(tmp_path / "mm.ply"), mm)
    with pytest.raises(DataFormatError, match="expected metres"):
        read_mesh_file(tmp_path / "mm.ply")


def test_completeness_by_part(bottle_truth):
    """Only the neck: its part is covered, the body is not (but for the band next to it)."""
    from pointshape.evaluation import score_points

    neck = bottle_truth.sample_parts["neck"]
    s = score_points(bottle_truth.samples[neck], bottle_truth)
    assert s["completeness_by_part"]["neck"] == 1.0
    assert s["completeness_by_part"]["body"] == 0.0
    assert 0.0 < s["completeness_by_part"]["shoulder"] < 0.2


def test_object_only_counts_the_table_as_free(run_dir, capsys):
    """The grid marks the voxels under the table solid: right by default, wrong with
    --object-only."""
    code = main(["evaluate", "reconstruction", str(run_dir), TRUTH, "--object-only", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out.strip().splitlines()[-1])
    assert report["support_is_solid"] is False
    assert report["maps"]["fused"]["occupancy"]["brier"] > 0.05
