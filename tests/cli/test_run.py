"""`pointshape run`: exit statuses, messages and the run folder contract."""

import json
import shutil

import numpy as np
import pytest

from pointshape.cli import main

WINE = "pipelines/wine_bottle.yaml"


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def foundation_pipeline(tmp_path, pipelines_dir, datasets):
    """The foundation part of wine_bottle.yaml (read, filter, render skipped, export)."""
    p = tmp_path / "pipes" / "p.yaml"
    p.parent.mkdir()
    p.write_text(
        f"name: found\ninput: {datasets / 'wine_bottle' / 'recording.txt'}\nsteps:\n"
        f"  - op: read_tracker\n"
        f"    device: {pipelines_dir.parent / 'configs/devices/polhemus_liberty.yaml'}\n"
        "    units: cm\n    sample_rate_hz: 15\n"
        "  - op: filter_outliers\n    std_ratio: 3.0\n"
        "  - op: export_cloud\n    formats: [ply, pcd]\n"
    )
    return p


def test_run_writes_result_manifest_and_exports(capsys, tmp_path, foundation_pipeline):
    out = tmp_path / "run"
    code, stdout, err = _run(capsys, "run", str(foundation_pipeline), "--out", str(out))
    assert code == 0, err
    assert "1800 points" in stdout and str(out) in stdout
    result = json.loads((out / "result.json").read_text())
    assert result["n_points"] == 1800 and result["n_outliers"] > 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["step_seconds"]) == {
        "0:read_tracker",
        "1:filter_outliers",
        "2:export_cloud",
    }
    assert any(k.endswith("recording.txt") for k in manifest["inputs_sha256"])
    assert manifest["config"]["steps"][1]["std_ratio"] == 3.0
    assert "numpy" in manifest["versions"]
    assert (out / "points.ply").stat().st_size > 0 and (out / "points.pcd").stat().st_size > 0


def test_units_override_changes_scale(capsys, tmp_path, foundation_pipeline):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _run(capsys, "run", str(foundation_pipeline), "--out", str(a))[0] == 0
    assert _run(capsys, "run", str(foundation_pipeline), "--out", str(b), "--units", "in")[0] == 0
    ra = json.loads((a / "result.json").read_text())
    rb = json.loads((b / "result.json").read_text())
    assert ra["units"] == "cm" and rb["units"] == "in"
    from pointshape.cloud import points_of
    from pointshape.io.clouds import read_cloud

    ext_a = np.ptp(points_of(read_cloud(a / "points.ply")), axis=0)
    ext_b = np.ptp(points_of(read_cloud(b / "points.ply")), axis=0)
    np.testing.assert_allclose(ext_b / ext_a, 2.54, rtol=0.02)


def test_bad_config_exit_2_one_line_per_problem(capsys, tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: bad\nsteps:\n  - op: filter_outliers\n    std_ratio: zero\n  - op: nope\n")
    code, out, err = _run(capsys, "run", str(p), "--out", str(tmp_path / "o"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"error: {p}:4: steps.0.std_ratio:")
    assert lines[1].startswith(f"error: {p}:5: steps.1:")
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_bad_input_file_exit_2_names_file_and_line(capsys, tmp_path, foundation_pipeline, datasets):
    rec = tmp_path / "data" / "rec.txt"
    rec.parent.mkdir()
    lines = (datasets / "wine_bottle" / "recording.txt").read_bytes().split(b"\r\n")
    lines[6] = b"01    19.5 abc 24.9 21.4 -65.1 -179.9"
    rec.write_bytes(b"\r\n".join(lines))
    code, out, err = _run(
        capsys, "run", str(foundation_pipeline), "--input", str(rec), "--out", str(tmp_path / "o")
    )
    assert code == 2
    assert err.startswith(f"error: {rec}:7:"), err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists(), "a failed run must not leave a result folder"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".o.partial")]


def test_missing_input_and_bad_option(capsys, tmp_path, foundation_pipeline):
    code, _, err = _run(capsys, "run", str(foundation_pipeline), "--input", str(tmp_path / "x.txt"))
    assert code == 2 and "no such file" in err
    code, _, err = _run(capsys, "run", str(foundation_pipeline), "--units", "furlong")
    assert code == 2 and "furlong" in err


def test_set_override_reaches_the_step(capsys, tmp_path, foundation_pipeline):
    out = tmp_path / "run"
    code, _, err = _run(
        capsys,
        "run",
        str(foundation_pipeline),
        "--out",
        str(out),
        "--set",
        "filter_outliers.std_ratio=0.5",
    )
    assert code == 0, err
    tight = json.loads((out / "result.json").read_text())["n_outliers"]
    code, _, _ = _run(
        capsys,
        "run",
        str(foundation_pipeline),
        "--out",
        str(out),
        "--set",
        "filter_outliers.std_ratio=5",
    )
    loose = json.loads((out / "result.json").read_text())["n_outliers"]
    assert tight > loose
    code, _, err = _run(
        capsys, "run", str(foundation_pipeline), "--set", "filter_outliers.std_ratio=-1"
    )
    assert code == 2 and "--set" not in err and "std_ratio" in err


def test_refuses_to_write_into_input_folder_or_user_folder(
    capsys, tmp_path, foundation_pipeline, datasets
):
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(datasets / "wine_bottle" / "recording.txt", data / "rec.txt")
    code, _, err = _run(
        capsys,
        "run",
        str(foundation_pipeline),
        "--input",
        str(data / "rec.txt"),
        "--out",
        str(data / "out"),
    )
    assert code == 2 and "folder of input" in err and "--allow-input-folder" in err
    assert sorted(p.name for p in data.iterdir()) == ["rec.txt"]
    # Told to: a new folder inside the input's folder is fine, the input itself untouched.
    code, _, err = _run(
        capsys,
        "run",
        str(foundation_pipeline),
        "--input",
        str(data / "rec.txt"),
        "--out",
        str(data / "out"),
        "--allow-input-folder",
    )
    assert code == 0, err
    assert (data / "out" / "result.json").exists() and (data / "rec.txt").exists()
    code, _, err = _run(
        capsys,
        "run",
        str(foundation_pipeline),
        "--input",
        str(data / "rec.txt"),
        "--out",
        str(data),
        "--allow-input-folder",
    )
    assert code == 2 and "not made by pointshape" in err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    code, _, err = _run(capsys, "run", str(foundation_pipeline), "--out", str(mine))
    assert code == 2 and "not made by pointshape" in err
    assert (mine / "notes.txt").read_text() == "keep"


def test_step_needing_missing_cloud(capsys, tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("name: x\nsteps:\n  - op: export_cloud\n    cloud: nothing\n")
    code, _, err = _run(capsys, "run", str(p), "--out", str(tmp_path / "o"))
    assert code == 2 and "needs cloud 'nothing'" in err


def test_exit_code_of_typer_exit_is_kept(capsys):
    import typer

    from pointshape.cli.app import app

    @app.command("_exit_three", hidden=True)
    def _exit_three() -> None:
        raise typer.Exit(3)

    assert main(["_exit_three"]) == 3
    assert main(["--help"]) == 0
