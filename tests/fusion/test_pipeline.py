"""The fusion steps and pipelines/fusion.yaml: the run-folder contract and bad input."""

import json
import shutil

import numpy as np
import pytest

from pointshape import render
from pointshape.cli import main

FILES = [
    "tactile_mesh.ply",
    "stereo_mesh.ply",
    "fused_mesh.ply",
    "fused_mesh.obj",
    "tactile_mesh.obj",
    "stereo_mesh.obj",
    "tactile_occupancy.npz",
    "stereo_occupancy.npz",
    "fused_occupancy.npz",
    "fused_occupancy.ply",
    "fused.bt",
]


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def _pipeline(tmp_path, pipelines_dir, *, render_step: bool, voxel: float = 0.002, extra=""):
    text = (pipelines_dir / "fusion.yaml").read_text()
    text = text.replace("input: ../datasets/", f"input: {pipelines_dir.parent}/datasets/")
    text = text.replace("device: ../configs/", f"device: {pipelines_dir.parent}/configs/")
    text = text.replace("voxel_size: 0.002", f"voxel_size: {voxel}{extra}")
    if not render_step:
        text = text[: text.index("  - op: render_fusion")]
    p = tmp_path / "fusion.yaml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def wine_run(tmp_path_factory):
    """pipelines/fusion.yaml on the shipped wine-bottle session (renders where they work)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    tmp = tmp_path_factory.mktemp("fusion")
    ok, _ = render.probe()
    pipe = _pipeline(tmp, root / "pipelines", render_step=ok)
    out = tmp / "run"
    code = main(["run", str(pipe), "--out", str(out)])
    return code, out, ok


def test_fusion_pipeline_writes_the_contract(wine_run):
    code, out, ok = wine_run
    assert code == 0
    for name in FILES:
        assert (out / name).is_file(), name
    if ok:
        for name in ("fusion_mesh_iso.png", "fusion_mesh_front.png", "fusion_maps.png"):
            assert (out / name).stat().st_size > 1000
    fus = json.loads((out / "result.json").read_text())["fusion"]
    assert fus["voxel_size_m"] == 0.002
    lo, hi = np.asarray(fus["roi_min"]), np.asarray(fus["roi_max"])
    assert np.all(hi - lo > 0.1) and np.all(hi - lo < 0.5)
    for name in ("tactile", "stereo", "fused"):
        assert fus[name]["n_observed"] > fus[name]["n_occupied"] > 0
    assert fus["fused"]["n_observed"] >= max(
        fus["tactile"]["n_observed"], fus["stereo"]["n_observed"]
    )
    assert {"stereo", "tactile", "fuse", "mesh"} <= set(fus["seconds"])
    assert fus["stereo_empty"] is False
    assert 1000 < fus["n_contacts"] < fus["n_samples"] == 1800
    assert fus["n_rays"] > fus["n_stereo_points_in_roi"] > 10_000
    with np.load(out / "fused_occupancy.npz") as z:
        assert z["ijk"].dtype == np.int32 and len(z["ijk"]) == fus["fused"]["n_observed"]
        assert np.allclose(z["origin"], lo)


def _scores(out, truth):
    from pointshape.evaluation import evaluate_run, load_truth

    return evaluate_run(out, load_truth(truth))["maps"]


def test_fused_map_beats_each_sensor_on_the_wine_bottle(wine_run, datasets):
    """The issue's bar, scored by pointshape.evaluation (which does not import fusion)."""
    code, out, _ = wine_run
    assert code == 0
    maps = _scores(out, datasets / "wine_bottle" / "truth.json")
    fused = maps["fused"]["mesh"]["completeness"]
    best = max(maps["tactile"]["mesh"]["completeness"], maps["stereo"]["mesh"]["completeness"])
    assert fused >= 0.85 and fused >= best + 0.10
    assert maps["fused"]["mesh"]["within_threshold"] >= 0.90
    assert maps["fused"]["occupancy"]["brier"] <= 0.15
    assert maps["fused"]["occupancy"]["ece"] <= 0.15


def test_fused_map_beats_each_sensor_on_the_mug(capsys, tmp_path, pipelines_dir, datasets):
    """The second shipped session: only touch sees the handle and the back of the mug."""
    pipe = _pipeline(tmp_path, pipelines_dir, render_step=False)
    out = tmp_path / "mug"
    code, _, err = _run(
        capsys,
        "run",
        str(pipe),
        "--input",
        str(datasets / "mug_session" / "recording.txt"),
        "--set",
        "read_stereo.left=stereo/mug/left.png",
        "--set",
        "read_stereo.right=stereo/mug/right.png",
        "--set",
        "read_stereo.rig=stereo/mug/rig.json",
        "--out",
        str(out),
    )
    assert code == 0, err
    maps = _scores(out, datasets / "mug_session" / "truth.json")
    fused = maps["fused"]["mesh"]
    best = max(maps["tactile"]["mesh"]["completeness"], maps["stereo"]["mesh"]["completeness"])
    assert fused["completeness"] >= 0.85 and fused["completeness"] >= best + 0.10
    assert fused["completeness_by_part"]["handle"] > 0.7  # touch alone closes the handle
    assert fused["within_threshold"] >= 0.90
    assert maps["fused"]["occupancy"]["brier"] <= 0.15
    assert maps["fused"]["occupancy"]["ece"] <= 0.15


@pytest.mark.parametrize(
    "setting, message",
    [
        ("touch_map.voxel_size=0", "voxel_size"),
        ("touch_map.voxel_size=-0.002", "voxel_size"),
    ],
)
def test_bad_grids_are_config_errors(capsys, tmp_path, pipelines_dir, setting, message):
    pipe = _pipeline(tmp_path, pipelines_dir, render_step=False)
    code, _, err = _run(capsys, "run", str(pipe), "--out", str(tmp_path / "r"), "--set", setting)
    assert code == 2
    assert message in err and "Traceback" not in err


def test_too_many_voxels_names_the_count(capsys, tmp_path, pipelines_dir):
    pipe = _pipeline(tmp_path, pipelines_dir, render_step=False)
    code, _, err = _run(
        capsys,
        "run",
        str(pipe),
        "--out",
        str(tmp_path / "r"),
        "--set",
        "touch_map.voxel_size=0.0002",
    )
    assert code == 2 and "max_voxels" in err and "more than the limit" in err


def test_a_rig_without_its_pose(capsys, tmp_path, pipelines_dir, datasets):
    session = tmp_path / "session"
    shutil.copytree(datasets / "wine_bottle", session, ignore=shutil.ignore_patterns("calibration"))
    rig_path = session / "stereo" / "bottle" / "rig.json"
    rig = json.loads(rig_path.read_text())
    del rig["camera_left2world"]
    rig_path.write_text(json.dumps(rig))
    pipe = _pipeline(tmp_path, pipelines_dir, render_step=False, voxel=0.004)
    code, _, err = _run(
        capsys,
        "run",
        str(pipe),
        "--input",
        str(session / "recording.txt"),
        "--out",
        str(tmp_path / "r"),
    )
    assert code == 2 and "camera_left2world" in err and "rig.json" in err


def test_no_stereo_point_in_the_roi(capsys, tmp_path, pipelines_dir, datasets):
    """No stereo point (none nearer than 0.3 m): the stereo map is empty, fused = tactile."""
    pipe = _pipeline(tmp_path, pipelines_dir, render_step=False, voxel=0.004)
    text = pipe.read_text().replace(
        "    sigma_d_px: 0.25\n", "    sigma_d_px: 0.25\n    max_depth_m: 0.3\n"
    )
    text = text[: text.index("  - op: stereo_cloud")] + text[text.index("  - op: fuse_maps") :]
    text = text[: text.index("  - op: export_cloud")]
    pipe.write_text(text)
    out = tmp_path / "r"
    code, _, err = _run(capsys, "run", str(pipe), "--out", str(out))
    assert code == 0, err
    fus = json.loads((out / "result.json").read_text())["fusion"]
    assert fus["stereo_empty"] is True and any("stereo" in n for n in fus["notes"])
    assert fus["stereo"]["n_observed"] == 0
    with np.load(out / "fused_occupancy.npz") as f, np.load(out / "tactile_occupancy.npz") as t:
        assert np.array_equal(f["ijk"], t["ijk"]) and np.allclose(f["log_odds"], t["log_odds"])
    assert (out / "stereo_mesh.ply").read_text().startswith("ply")
    maps = _scores(out, datasets / "wine_bottle" / "truth.json")
    assert maps["stereo"]["mesh"]["completeness"] == 0
