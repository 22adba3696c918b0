"""Issue 10, defects 1 and 9: names that become file names are plain; no write escapes the run."""

from __future__ import annotations

import pytest

from pointshape.cli import main
from pointshape.errors import ConfigError
from pointshape.pipeline import RunContext, load_pipeline

from .conftest import ROOT, files_outside


def _pipeline(tmp_path, steps: str, name: str = "esc"):
    p = tmp_path / "pipes" / "p.yaml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(
        f"name: {name}\ninput: {ROOT / 'datasets/wine_bottle/recording.txt'}\nsteps:\n"
        f"  - op: read_tracker\n    device: {ROOT / 'configs/devices/polhemus_liberty.yaml'}\n"
        + steps
    )
    return p


@pytest.mark.parametrize(
    "bad", ["../../ESCAPED", "/tmp/pointshape-escape-test/ESCAPED", "..", ".", ".hidden", "a/b"]
)
def test_cloud_name_with_a_path_is_refused(tmp_path, capsys, bad):
    pipe = _pipeline(tmp_path, f"    output: '{bad}'\n  - op: export_cloud\n    cloud: '{bad}'\n")
    before = files_outside(tmp_path)
    code = main(["run", str(pipe), "--out", str(tmp_path / "work" / "run")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "output" in err and "plain name" in err
    assert files_outside(tmp_path) == before
    assert not (tmp_path / "work").exists()


@pytest.mark.parametrize(
    "key,op",
    [
        ("output", "filter_outliers"),
        ("cloud", "filter_outliers"),
        ("cloud", "export_cloud"),
        ("name", "export_cloud"),
        ("name", "render"),
        ("combined", "export_meshes"),
    ],
)
def test_every_name_field_is_checked(tmp_path, key, op):
    pipe = _pipeline(tmp_path, f"  - op: {op}\n    {key}: ../x\n")
    with pytest.raises(ConfigError, match=rf"p.yaml:\d+: steps\.1\.{key}: .*plain name"):
        load_pipeline(pipe)


def test_plain_names_still_pass(tmp_path):
    pipe = _pipeline(
        tmp_path, "    output: raw_1.v2\n  - op: export_cloud\n    cloud: raw_1.v2\n    name: a-b\n"
    )
    assert load_pipeline(pipe).steps[1].cloud == "raw_1.v2"


def test_pipeline_name_dotdot_is_refused(tmp_path, capsys, monkeypatch):
    """``name: '..'`` made the default run folder outputs/.., replacing the current folder."""
    pipe = _pipeline(tmp_path, "", name="'..'")
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    (cwd / "keep.txt").write_text("user data")
    monkeypatch.chdir(cwd)
    code = main(["run", str(pipe)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "name" in err and "plain name" in err
    assert (cwd / "keep.txt").read_text() == "user data"


@pytest.mark.parametrize("bad", ["../x.ply", "/tmp/x.ply", "a/../../x.ply", ""])
def test_output_refuses_a_path_outside_the_run_folder(tmp_path, bad):
    """The one place every step's output path passes: nothing outside the staging folder."""
    ctx = RunContext(base_dir=tmp_path, out_dir=tmp_path / "stage")
    (tmp_path / "stage").mkdir()
    with pytest.raises(ConfigError, match="outside the run folder|not a file name"):
        ctx.output(bad)
    assert ctx.outputs == []


def test_output_inside_is_recorded(tmp_path):
    ctx = RunContext(base_dir=tmp_path, out_dir=tmp_path / "stage")
    (tmp_path / "stage").mkdir()
    path = ctx.output("sub/a.png")
    assert path == tmp_path / "stage" / "sub" / "a.png" and ctx.outputs == ["sub/a.png"]
