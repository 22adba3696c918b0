"""``pointshape simulate``: files written, reproducible bytes, clear errors with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pointshape.cli import main

OBJECTS = Path(__file__).resolve().parents[2] / "configs" / "objects"


def _run(capsys, *args):
    code = main(["simulate", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_writes_recording_and_truth(tmp_path, capsys):
    out = tmp_path / "bottle"
    code, stdout, _ = _run(
        capsys, OBJECTS / "wine_bottle.yaml", "--out", out, "--seed", 2, "--json"
    )
    assert code == 0
    lines = (out / "recording.txt").read_bytes().split(b"\r\n")
    assert len(lines) == 1801 and lines[-1] == b""  # 1800 CR LF lines
    assert lines[0].startswith(b"01 ") and lines[1].startswith(b"02 ")
    truth = json.loads((out / "truth.json").read_text())
    assert truth["seed"] == 2 and truth["object"] == "wine_bottle"
    assert "recording.txt" in stdout and "truth.json" in stdout
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["n_samples"] == 1800 and summary["units"] == "cm"


def test_same_seed_gives_identical_bytes(tmp_path, capsys):
    for d in ("a", "b", "c"):
        seed = 7 if d != "c" else 8
        assert _run(capsys, "ball_on_post", "--out", tmp_path / d, "--seed", seed)[0] == 0
    for f in ("recording.txt", "truth.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    a, c = (tmp_path / d / "recording.txt" for d in ("a", "c"))
    assert a.read_bytes() != c.read_bytes()


def test_options(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, _ = _run(
        capsys,
        "ball",
        "--out",
        out,
        "--duration",
        10,
        "--rate",
        30,
        "--units",
        "in",
        "--sensor-offset-mm",
        4,
    )
    assert code == 0
    truth = json.loads((out / "truth.json").read_text())
    assert truth["n_frames"] == 300 and truth["recording"]["units"] == "in"
    assert truth["sensor_offset_m"] == [0.0, 0.0, 0.004]
    assert len((out / "recording.txt").read_bytes().split(b"\r\n")) == 601
    # A second run replaces the folder it made.
    assert _run(capsys, "ball", "--out", out, "--duration", 8)[0] == 0
    assert json.loads((out / "truth.json").read_text())["n_frames"] == 120


@pytest.mark.parametrize(
    "args, message",
    [
        (["nope.yaml"], "nope.yaml: file not found"),
        (["no_such_object"], "no such object file; known objects:"),
        (["ball", "--duration", "2"], "use a duration of at least"),
        (["ball", "--rate", "0"], "--rate: expected"),
        (["ball", "--sensor-offset-mm", "-1"], "--sensor-offset-mm: expected"),
        (["ball", "--seed", "-3"], "--seed: expected"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, capsys, args, message):
    code, _, err = _run(capsys, *args, "--out", tmp_path / "x")
    assert code == 2
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_bad_object_file_names_file_line_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: bad\nprimitives:\n  - type: sphere\n    name: s\n"
        "    center: [0, 0, 0]\n    radius: 12\n"
    )
    code, _, err = _run(capsys, bad, "--out", tmp_path / "x")
    assert code == 2
    assert f"error: {bad}:6: primitives.0.radius:" in err


def test_bad_option_value_is_a_usage_error(tmp_path, capsys):
    code, _, err = _run(capsys, "ball", "--out", tmp_path / "x", "--units", "mm")
    assert code == 2 and "--units" in err


def test_refuses_to_overwrite_user_data(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    code, _, err = _run(capsys, "ball", "--out", mine)
    assert code == 2 and "not made by pointshape" in err
    assert (mine / "notes.txt").read_text() == "keep me"
