"""The shape pipelines end to end: wine_bottle.yaml, tactile_shape.yaml, cloud_shape.yaml.

The retrieval is checked on render-free copies of the shipped pipelines (same steps, same
folder, so relative paths resolve the same); one test runs a whole pipeline with its
renders when offscreen rendering works here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointshape.errors import ConfigError, DataFormatError
from pointshape.io.yamlio import load_mapping
from pointshape.pipeline import run_pipeline
from pointshape.pipeline.config import load_pipeline, parse_pipeline

ROOT = Path(__file__).resolve().parents[2]
PIPELINES = ROOT / "pipelines"
DATASETS = ROOT / "datasets"


def _angle_deg(a, b) -> float:
    c = abs(float(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(c, 1.0))))


def without_renders(name: str, **header):
    """The shipped pipeline minus its render steps, parsed as if it sat in pipelines/."""
    data, lines = load_mapping(PIPELINES / name)
    data["steps"] = [s for s in data["steps"] if s.get("op") != "render"]
    data.update(header)
    return parse_pipeline(data, PIPELINES / name, lines)


def test_wine_bottle_pipeline(tmp_path):
    report = run_pipeline(without_renders("wine_bottle.yaml"), tmp_path / "run")
    out = report.out_dir
    result = json.loads((out / "result.json").read_text())
    truth = json.loads((DATASETS / "wine_bottle" / "truth.json").read_text())
    t = {p["name"]: p for p in truth["primitives"]}
    prims = result["primitives"]
    assert [p["type"] for p in prims] == ["cylinder", "cylinder"]
    body, neck = sorted(prims, key=lambda p: -p["radius"])
    assert abs(body["radius"] - t["body"]["radius"]) < 1.5e-3
    assert abs(neck["radius"] - t["neck"]["radius"]) < 1.5e-3
    assert _angle_deg(body["axis"], t["body"]["axis"]) < 2
    assert _angle_deg(neck["axis"], t["neck"]["axis"]) < 2
    # outliers: the statistical filter's and the mixture's, counted together
    removed = result["filters"][0]["removed"]
    assert result["n_outliers"] == removed + result["retrieval"]["n_mixture_outliers"]
    assert result["retrieval"]["n_mixture_outliers"] > 0
    # meshes: one PLY and one OBJ per primitive, plus the combined file
    names = {p.name for p in out.iterdir()}
    for i, p in enumerate(prims):
        assert {f"primitive_{i}_{p['type']}.ply", f"primitive_{i}_{p['type']}.obj"} <= names
    assert {"primitives.ply", "primitives.obj", "points.ply", "manifest.json"} <= names
    manifest = json.loads((out / "manifest.json").read_text())
    assert "primitives.obj" in manifest["outputs"]
    # the exported cloud carries the per-point primitive label
    import open3d as o3d

    pcd = o3d.t.io.read_point_cloud(str(out / "points.ply"))
    labels = pcd.point["label"].numpy().ravel()
    assert set(np.unique(labels)) == {-1, 0, 1}


def test_tactile_shape_is_neutral(tmp_path):
    # no sensor offset: the fingernail sensors ride 6 mm above the skin, so radii grow by it
    pipe = without_renders("tactile_shape.yaml")
    report = run_pipeline(
        pipe,
        tmp_path / "run",
        input_path=DATASETS / "objects" / "tilted_can" / "recording.txt",
        units="cm",
    )
    (can,) = report.result["primitives"]
    assert report.result["sensor_offset_m"] is None
    assert can["type"] == "cylinder"
    assert can["radius"] == pytest.approx(0.033 + 0.006, abs=1.5e-3)


def test_cloud_shape_pipeline_on_the_pcl_mug_scene(tmp_path):
    report = run_pipeline(without_renders("cloud_shape.yaml"), tmp_path / "run")
    prims = report.result["primitives"]
    types = [p["type"] for p in prims]
    assert types[0] == "plane" and types.count("plane") == 1
    table = prims[0]
    # PCL's tutorial plane: -0.0161854, 0.837724, 0.545855
    assert _angle_deg(table["normal"], [-0.0161854, 0.837724, 0.545855]) < 1.0
    # the mug: one cylinder, or two concentric ones (its outer wall, and the inner wall
    # seen through the opening, 3 mm apart); it stands on the table; PCL's RANSAC radius
    # is 0.0396 m
    mugs = [p for p in prims if p["type"] == "cylinder"]
    assert 1 <= len(mugs) <= 2 and len(prims) == 1 + len(mugs)
    # issue 11: exactly one mug cylinder, within 2 mm of PCL's 39.6 mm, its axis within 3
    # degrees of the table normal (a mug stands on its table), type and posterior agreeing
    (mug,) = mugs
    assert abs(mug["radius"] - 0.0396354) < 0.002
    assert _angle_deg(mug["axis"], table["normal"]) < 3.0
    assert max(mug["posterior"], key=mug["posterior"].get) == "cylinder"
    assert "notes" not in mug
    for mug in mugs:
        assert _angle_deg(mug["axis"], table["normal"]) < 5.0
        assert 0.037 < mug["radius"] < 0.046
        assert 0.07 < mug["height"] < 0.13
        assert np.linalg.norm(np.subtract(mug["center"], mugs[0]["center"])) < 0.03
    # DESIGN.md: a cylinder's centre is the midpoint of its axis segment, whose length is
    # the height: the extent along the axis of the points labelled with it
    import open3d as o3d

    pcd = o3d.t.io.read_point_cloud(str(report.out_dir / "labelled.ply"))
    xyz = pcd.point.positions.numpy().astype(np.float64)
    labels = pcd.point["label"].numpy().ravel()
    for i, p in enumerate(prims):
        if p["type"] != "cylinder":
            continue
        t = (xyz[labels == i] - p["center"]) @ np.asarray(p["axis"])
        assert len(t) == p["n_points"]
        assert abs(0.5 * (t.min() + t.max())) < 1e-4
        assert p["height"] == pytest.approx(t.max() - t.min(), abs=1e-4)
    assert report.result["n_points_read"] == 209280
    assert 3000 < report.result["n_points"] < 6000  # crop + 8 mm voxels
    # the data-derived crop cuts exactly what PCL's pass-through (z in [0, 1.5] m) cuts
    assert report.result["n_points_background"] == 209280 - 139897


def test_cloud_shape_defaults_on_a_scan_looking_along_minus_z(tmp_path):
    """pyRANSAC-3D's box scan (z < 0 in its camera frame) runs with the defaults: no fixed
    crop box; its three visible faces come out as three near-perpendicular planes, one
    of them Open3D's dominant plane (datasets/pyransac3d/SOURCE.md)."""
    report = run_pipeline(
        without_renders("cloud_shape.yaml"),
        tmp_path / "run",
        input_path=DATASETS / "pyransac3d" / "caixa.ply",
    )
    assert report.result["n_points_background"] == 0
    planes = [p for p in report.result["primitives"] if p["type"] == "plane"]
    faces = sorted(planes, key=lambda p: -p["n_points"])[:3]
    assert all(f["n_points"] > 1000 for f in faces)
    for i in range(3):
        for j in range(i + 1, 3):
            assert abs(_angle_deg(faces[i]["normal"], faces[j]["normal"]) - 90) < 10
    assert min(_angle_deg(f["normal"], [0.719, -0.248, 0.6493]) for f in faces) < 2.0
    assert not [p for p in report.result["primitives"] if p["type"] != "plane"]


def _mug_with(tmp_path, **shapes):
    data, lines = load_mapping(PIPELINES / "cloud_shape.yaml")
    data["steps"] = [s for s in data["steps"] if s.get("op") != "render"]
    step = next(s for s in data["steps"] if s.get("id") == "shapes")
    for key, value in shapes.items():
        step[key] = step.get(key, {}) | value if key == "merge" else value
    return run_pipeline(parse_pipeline(data, PIPELINES / "cloud_shape.yaml", lines), tmp_path / "r")


@pytest.mark.slow
@pytest.mark.parametrize("k0", [15, 25, 30, 40])
def test_pcl_mug_does_not_depend_on_k0(tmp_path, k0):
    """Issue 11 items 1-2: with K0 25-40 the mug's cylinder was seeded on one arc of its
    wall (the other arc's component under the minimum size) and stayed there: 3.3 deg at
    K0 25, r 42.3 mm at 30, 3.5 deg at 40. Grown over the unexplained points near it, it
    takes the other arc: the issue's "Done when" holds at every K0."""
    report = _mug_with(tmp_path, k0=k0)
    prims = report.result["primitives"]
    table, (mug,) = prims[0], [p for p in prims if p["type"] == "cylinder"]
    assert abs(mug["radius"] - 0.0396) < 0.002
    assert _angle_deg(mug["axis"], table["normal"]) < 3.0


def test_growing_is_what_takes_the_mugs_second_arc(tmp_path):
    """The test above can fail: without growing, K0 30 gives the one-arc cylinder."""
    grown = _mug_with(tmp_path / "a", k0=30)
    assert [g["n_points"][1] > g["n_points"][0] for g in grown.result["retrieval"]["grown"]] == [
        True
    ]
    # the labelled cloud agrees with the grown primitive's count
    import open3d as o3d

    labels = np.asarray(
        o3d.t.io.read_point_cloud(str(grown.out_dir / "labelled.ply")).point["label"].numpy()
    ).ravel()
    for i, p in enumerate(grown.result["primitives"]):
        assert int((labels == i).sum()) == p["n_points"]
    plain = _mug_with(tmp_path / "b", k0=30, merge={"grow": False})
    (mug,) = [p for p in plain.result["primitives"] if p["type"] == "cylinder"]
    assert mug["radius"] > 0.0416 and plain.result["retrieval"]["grown"] == []


@pytest.mark.slow
@pytest.mark.parametrize("k0", [20, 30, 40])
def test_caixa_gives_no_curved_primitive_at_any_k0(tmp_path, k0):
    """Issue 11 item 2: with K0 = 30 a component on the box's rounded edge was a 118.5 mm
    cylinder, which then took the ring where its surface cuts the top face (819 points,
    63 % of them on the three faces). A sphere or cylinder mostly on larger primitives is
    now where they meet, not a shape; the three faces come out at every K0."""
    data, lines = load_mapping(PIPELINES / "cloud_shape.yaml")
    data["steps"] = [s for s in data["steps"] if s.get("op") != "render"]
    next(s for s in data["steps"] if s.get("id") == "shapes")["k0"] = k0
    pipe = parse_pipeline(data, PIPELINES / "cloud_shape.yaml", lines)
    report = run_pipeline(pipe, tmp_path / "run", input_path=DATASETS / "pyransac3d" / "caixa.ply")
    prims = report.result["primitives"]
    assert [p["type"] for p in prims if p["type"] != "plane"] == []
    faces = sorted(prims, key=lambda p: -p["n_points"])[:3]
    assert all(f["n_points"] > 3000 for f in faces)
    for i in range(3):
        for j in range(i + 1, 3):
            assert abs(_angle_deg(faces[i]["normal"], faces[j]["normal"]) - 90) < 10
    if k0 == 30:
        why = [r["reason"] for r in report.result["retrieval"]["rejected"]]
        assert any("lies where larger primitives meet" in w for w in why), why


def test_read_cloud_units_and_crop(tmp_path):
    pts = np.random.default_rng(0).uniform(0, 100, (500, 3))  # centimetres
    (tmp_path / "in").mkdir()
    np.savetxt(tmp_path / "in" / "scan.xyz", pts)
    data = {
        "name": "t",
        "steps": [
            {"op": "read_cloud", "units": "cm", "crop_max": [0.5, 2.0, 2.0], "voxel_size": 0.02},
            {"op": "export_cloud", "formats": ["xyz"]},
        ],
    }
    pipe = parse_pipeline(data, tmp_path / "t.yaml")
    report = run_pipeline(pipe, tmp_path / "run", input_path=tmp_path / "in" / "scan.xyz")
    out = np.loadtxt(report.out_dir / "points.xyz")
    assert out[:, 0].max() <= 0.5 and out.max() <= 1.0 and out.min() >= 0.0
    assert report.result["n_points_read"] == 500
    assert report.result["n_points"] == len(out) < 500


def test_bad_input_and_config(tmp_path):
    with pytest.raises(ConfigError, match="bogus"):
        load_pipeline(PIPELINES / "cloud_shape.yaml", ["shapes.merge.bogus=1"])
    with pytest.raises(ConfigError, match="tol"):
        load_pipeline(PIPELINES / "wine_bottle.yaml", ["shapes.merge.tol=-1"])
    pipe = without_renders("cloud_shape.yaml")
    (tmp_path / "in").mkdir()
    with pytest.raises(DataFormatError, match="file not found"):
        run_pipeline(pipe, tmp_path / "a", input_path=tmp_path / "in" / "missing.pcd")
    np.savetxt(tmp_path / "in" / "far.xyz", np.full((50, 3), 5.0))
    # PCL's pass-through, now an option (the default crop is the depth gap)
    data, lines = load_mapping(PIPELINES / "cloud_shape.yaml")
    data["steps"] = [s for s in data["steps"] if s.get("op") != "render"]
    data["steps"][0].update(crop_min=[-10, -10, 0], crop_max=[10, 10, 1.5])
    boxed = parse_pipeline(data, PIPELINES / "cloud_shape.yaml", lines)
    with pytest.raises(DataFormatError, match="no point inside the crop box"):
        run_pipeline(boxed, tmp_path / "b", input_path=tmp_path / "in" / "far.xyz")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_cli_reports_bad_config_in_one_line(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pointshape",
            "run",
            str(PIPELINES / "wine_bottle.yaml"),
            "--out",
            str(tmp_path / "x"),
            "--set",
            "shapes.merge.min_fraction=2",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "min_fraction" in proc.stderr and "Traceback" not in proc.stderr


def test_full_wine_bottle_run_with_renders(tmp_path):
    from pointshape.render import probe

    ok, reason = probe()
    if not ok:
        pytest.skip(f"offscreen rendering unavailable: {reason}")
    report = run_pipeline(load_pipeline(PIPELINES / "wine_bottle.yaml"), tmp_path / "run")
    names = {p.name for p in report.out_dir.iterdir()}
    assert {"primitives_iso.png", "primitives_front.png", "components.png"} <= names
    renders = {r["file"]: r for r in report.result["renders"]}
    assert renders["primitives_iso.png"]["n_meshes"] == 2


def _clorox(tmp_path, voxel_size=None, **shapes):
    data, lines = load_mapping(PIPELINES / "cloud_shape.yaml")
    data["steps"] = [s for s in data["steps"] if s.get("op") != "render"]
    if voxel_size is not None:
        next(s for s in data["steps"] if s.get("op") == "read_cloud")["voxel_size"] = voxel_size
    step = next(s for s in data["steps"] if s.get("id") == "shapes")
    for key, value in shapes.items():
        if key == "merge":
            step["merge"] = step.get("merge", {}) | value
        else:
            step[key] = value
    pipe = parse_pipeline(data, PIPELINES / "cloud_shape.yaml", lines)
    src = DATASETS / "pcl_clorox" / "milk_cartoon_all_small_clorox.pcd"
    return run_pipeline(pipe, tmp_path / "run", input_path=src).result


def _table_bottle_and_sides(result) -> list[dict]:
    """Check the table (first, most points) and the Clorox bottle (the one cylinder, r about
    63 mm, along the table normal); return the carton's sides (planes upright near it)."""
    prims = result["primitives"]
    table = prims[0]
    assert table["type"] == "plane" and table["n_points"] > 0.5 * result["n_points"]
    cylinders = [p for p in prims if p["type"] == "cylinder"]
    assert len(cylinders) == 1, [(p["type"], p["n_points"]) for p in prims]
    (bottle,) = cylinders
    assert abs(bottle["radius"] - 0.063) < 0.003
    assert _angle_deg(bottle["axis"], table["normal"]) < 3.0
    return [
        p
        for p in prims[1:]
        if p["type"] == "plane"
        and abs(_angle_deg(p["normal"], table["normal"]) - 90) < 3
        and np.linalg.norm(np.subtract(p["center"], bottle["center"])) < 0.4
    ]


def test_pcls_clorox_scene_with_defaults_bottle_carton_and_no_jug_cylinder(tmp_path):
    """Issue 11's "Done when" on PCL's carton-and-bottle scene, with the defaults: the table
    takes most components of the first mixture; the second pass (the default, as a sixth of
    the inliers is left unexplained) gives the Clorox bottle (r about 63 mm, standing on the
    table) and the carton's two visible sides; the detergent jug, which a cylinder 14.5
    degrees off the table fits almost at the noise level, is no cylinder: its slice radii
    (31-81 mm against 85 mm) do not hold along the axis, and its points stay unexplained."""
    result = _clorox(tmp_path)
    # the bottle is the only cylinder: the jug is not reported as a cylinder
    assert len(_table_bottle_and_sides(result)) >= 2
    second = result["retrieval"]["second_pass"]
    assert second["n_primitives"] >= 3
    (jug,) = [r for r in second["rejected"] if "not constant along its axis" in r["reason"]]
    assert result["retrieval"]["n_unexplained"] > 494  # the jug's points are counted
    # the test can fail: without the radius-profile check the jug is a tilted cylinder
    loose = _clorox(tmp_path / "loose", merge={"max_radius_change": None})["primitives"]
    tilted = [
        p
        for p in loose
        if p["type"] == "cylinder" and _angle_deg(p["axis"], loose[0]["normal"]) > 10
    ]
    assert len(tilted) == 1 and 0.07 < tilted[0]["radius"] < 0.1
    # one pass only (the baseline): the table alone
    one = _clorox(tmp_path / "one", passes=1)["primitives"]
    assert [p["type"] for p in one] == ["plane"]


def test_pcls_clorox_scene_at_9_mm_the_jug_is_still_no_cylinder(tmp_path):
    """At 9 mm voxels the jug's slice radii (27-83 mm against 80 mm) have only two slices
    beyond the tolerance and their errors; their span (0.70 of the radius, the bottle's
    0.14) rejects it. The bottle stays the one cylinder."""
    prims = _clorox(tmp_path, voxel_size=0.009)["primitives"]
    (bottle,) = [p for p in prims if p["type"] == "cylinder"]
    assert abs(bottle["radius"] - 0.063) < 0.003
    assert _angle_deg(bottle["axis"], prims[0]["normal"]) < 3.0


@pytest.mark.slow
@pytest.mark.parametrize("k0", [15, 20, 30, 40])
def test_pcls_clorox_scene_does_not_depend_on_k0(tmp_path, k0):
    """Issue 11 item 2: the answer does not depend on the initial number of Gaussians. With
    K0 = 30 the second pass cut the bottle's body into two arcs (326 and 277 points) whose
    spheres do not explain each other; the pair was rejected without a fit and the bottle
    was lost. Two sphere-fitted parts are now tried as one cylinder (1.99 mm, against 3.9
    and 3.3 mm under their own spheres); the carton's faces, which planes fit, are not
    (two sides across its edge would be a 62 mm cylinder at 7.3 mm)."""
    assert len(_table_bottle_and_sides(_clorox(tmp_path, k0=k0))) == 2
