"""Tracker dispatch, device config, and the read_tracker pipeline step end to end."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pointshape.cloud import attributes_of, points_of
from pointshape.errors import ConfigError, DataFormatError
from pointshape.io.liberty import write_liberty_ascii, write_liberty_binary
from pointshape.io.recording import TrackerRecording
from pointshape.io.tracker import (
    SUFFIXES,
    DeviceConfig,
    find_tracker_file,
    format_of,
    load_device_config,
    read_tracker,
)
from pointshape.io.tracker_csv import write_tracker_csv
from pointshape.pipeline import load_pipeline, run_pipeline

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "configs" / "devices" / "polhemus_liberty.yaml"
POS_TOL_M = 0.5e-4 * 0.01  # cm files: 0.0001 cm resolution


def make_recording(n_frames: int = 10) -> TrackerRecording:
    rng = np.random.default_rng(7)
    n = 2 * n_frames
    return TrackerRecording(
        station=np.tile([1, 2], n_frames),
        position=rng.uniform(-0.3, 0.3, (n, 3)),
        euler_deg=rng.uniform(-80, 80, (n, 3)),
        time=np.repeat(np.arange(n_frames) / 15.0, 2),
        frame=np.repeat(np.arange(n_frames), 2),
    )


# --------------------------------------------------------------------------- dispatch


@pytest.mark.parametrize(
    ("name", "fmt"),
    [
        ("a.txt", "liberty-ascii"),
        ("a.LIBERTY", "liberty-ascii"),
        ("a.asc", "liberty-ascii"),
        ("a.bin", "liberty-binary"),
        ("a.lyb", "liberty-binary"),
        ("a.csv", "csv"),
    ],
)
def test_format_of_suffix(name, fmt):
    assert format_of(name) == fmt


def test_format_of_unknown_suffix():
    with pytest.raises(DataFormatError, match=r"suffix '\.dat'.*\.txt \(liberty-ascii\)"):
        format_of("rec.dat")


def test_read_tracker_dispatches_each_format(tmp_path):
    rec = make_recording()
    paths = [
        write_liberty_ascii(tmp_path / "a.txt", rec, "cm"),
        write_liberty_binary(tmp_path / "a.lyb", rec, "cm"),
        write_tracker_csv(tmp_path / "a.csv", rec, "cm"),
    ]
    for path in paths:
        got = read_tracker(path, units="cm", sample_rate_hz=15)
        np.testing.assert_allclose(got.position, rec.position, atol=1e-6, err_msg=str(path))
        np.testing.assert_array_equal(got.frame, rec.frame)
    # explicit format wins over the suffix
    odd = tmp_path / "recording.dat"
    odd.write_bytes(paths[0].read_bytes())
    assert len(read_tracker(odd, "liberty-ascii", units="cm")) == len(rec)
    with pytest.raises(ConfigError, match="format: expected"):
        read_tracker(odd, "fastrak", units="cm")


def test_read_tracker_needs_units_or_device(tmp_path):
    path = write_liberty_ascii(tmp_path / "a.txt", make_recording(), "cm")
    with pytest.raises(ConfigError, match="units not given"):
        read_tracker(path)
    dev = DeviceConfig(units="cm", sample_rate_hz=15)
    got = read_tracker(path, device=dev)
    np.testing.assert_allclose(got.time[-1], 9 / 15)
    # without a device: the Liberty's 240 Hz
    np.testing.assert_allclose(read_tracker(path, units="cm").time[-1], 9 / 240)


def test_read_tracker_device_stations_enforced(tmp_path):
    rec = make_recording()
    path = write_liberty_ascii(tmp_path / "a.txt", rec.of_station(1), "cm")
    with pytest.raises(DataFormatError, match=r"station 2 \(index\) missing"):
        read_tracker(path, device=DeviceConfig(units="cm"))
    one = DeviceConfig(units="cm", stations={1: "sensor"})
    assert len(read_tracker(path, device=one)) == 10


def test_find_tracker_file(tmp_path):
    with pytest.raises(DataFormatError, match="no tracker file"):
        find_tracker_file(tmp_path)
    (tmp_path / "truth.json").write_text("{}")
    path = write_liberty_ascii(tmp_path / "rec.txt", make_recording(), "cm")
    assert find_tracker_file(tmp_path) == path
    write_tracker_csv(tmp_path / "rec.csv", make_recording())
    with pytest.raises(DataFormatError, match=r"several tracker files \(rec.csv, rec.txt\)"):
        find_tracker_file(tmp_path)


# --------------------------------------------------------------------------- device config


def test_shipped_device_config():
    dev = load_device_config(SHIPPED)
    assert dev.units == "in" and dev.output_list == [2, 4, 1] and dev.sample_rate_hz == 240
    assert dev.stations == {1: "thumb", 2: "index"} and dev.sensor_offset_m is None
    np.testing.assert_array_equal(dev.tracker2world_matrix, np.eye(4))
    assert set(SUFFIXES.values()) == {"liberty-ascii", "liberty-binary", "csv"}


def test_device_config_errors_name_file_line_key(tmp_path):
    path = tmp_path / "dev.yaml"
    path.write_text(
        textwrap.dedent("""\
        units: furlong
        output_list: [2, 5, 1]
        sample_rate_hz: -3
        stations: {1: thumb, 300: index}
        tracker2world: [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        sensor_offset_m: [0, 0, 8]
        colour: red
        """)
    )
    with pytest.raises(ConfigError) as info:
        load_device_config(path)
    problems = info.value.problems
    text = "\n".join(problems)
    assert len(problems) == 7, text
    for line, key in [
        (1, "units"),
        (2, "output_list"),
        (3, "sample_rate_hz"),
        (4, "stations"),
        (5, "tracker2world"),
        (6, "sensor_offset_m"),
        (7, "colour"),
    ]:
        assert any(p.startswith(f"{path}:{line}: {key}") for p in problems), (key, text)
    assert "unknown item(s) [5]" in text and "unknown key" in text and "not a few mm" in text


def test_device_config_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_device_config(tmp_path / "nope.yaml")


# --------------------------------------------------------------------------- pipeline step


def _pipeline(tmp_path, extra: str = "", device: Path = SHIPPED) -> Path:
    path = tmp_path / "pipelines" / "p.yaml"
    path.parent.mkdir(exist_ok=True)
    text = (
        f"name: trk\nsteps:\n  - op: read_tracker\n    device: {device}\n    sample_rate_hz: 15\n"
    )
    path.write_text(text + textwrap.indent(extra, "  ") + "\n")
    return path


def test_step_reads_into_world_cloud(tmp_path):
    rec = make_recording()
    data = tmp_path / "data"
    data.mkdir()
    write_liberty_ascii(data / "rec.txt", rec, "cm")
    dev = tmp_path / "dev.yaml"
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    dev.write_text(
        SHIPPED.read_text()
        .replace("[1.0, 0.0, 0.0, 0.0]", "[1.0, 0.0, 0.0, 1.0]")
        .replace("[0.0, 1.0, 0.0, 0.0]", "[0.0, 1.0, 0.0, 2.0]")
        .replace("[0.0, 0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0, 3.0]")
    )
    pipe = load_pipeline(_pipeline(tmp_path, "- op: export_cloud\n  formats: [ply]", dev))
    report = run_pipeline(pipe, tmp_path / "out", input_path=data, units="cm")
    from pointshape.io.clouds import read_cloud

    exported = points_of(read_cloud(tmp_path / "out" / "points.ply"))
    np.testing.assert_allclose(exported, rec.position + [1.0, 2.0, 3.0], atol=1e-5)
    res = report.result
    assert res["n_points"] == 20 and res["n_skipped_lines"] == 0 and res["units"] == "cm"
    assert res["stations"] == {"1": "thumb", "2": "index"}
    assert res["duration_s"] == pytest.approx(9 / 15)
    saved = json.loads((tmp_path / "out" / "result.json").read_text())
    assert saved["units"] == "cm"
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert str(data / "rec.txt") in manifest["inputs_sha256"]
    assert str(dev) in manifest["inputs_sha256"]


def test_step_cloud_attributes_and_offset(tmp_path):
    from pointshape.pipeline.context import RunContext
    from pointshape.pipeline.steps.tracker import ReadTrackerParams, read_tracker

    rec = make_recording()
    path = write_liberty_ascii(tmp_path / "rec.txt", rec, "in")
    ctx = RunContext(base_dir=tmp_path, out_dir=tmp_path / "out", input_path=path)
    read_tracker(
        ctx, ReadTrackerParams(device=str(SHIPPED), sensor_offset_m=[0, 0, 0.01], output="touch")
    )
    pcd = ctx.clouds["touch"]
    attrs = attributes_of(pcd)
    assert attrs["station"].dtype == np.int32 and attrs["station"].shape == (20, 1)
    assert attrs["orientation"].shape == (20, 3) and attrs["time"].dtype == np.float64
    # shipped device: inches, 240 Hz
    np.testing.assert_allclose(attrs["time"][-1, 0], 9 / 240)
    from pointshape.sources.tactile import contact_points

    expect = contact_points(rec.position, rec.euler_deg, [0, 0, 0.01])
    np.testing.assert_allclose(points_of(pcd), expect, atol=0.5e-4 * 0.0254)
    np.testing.assert_array_equal(ctx.frames.get("tracker", "world"), np.eye(4))
    assert ctx.result["units"] == "in" and ctx.result["sensor_offset_m"] == [0, 0, 0.01]


def test_step_bad_input_and_skip(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    good = write_liberty_ascii(data / "rec.txt", make_recording(), "cm").read_bytes()
    (data / "rec.txt").write_bytes(good + b"02 1 2 3\r\n" + good)
    pipe = load_pipeline(_pipeline(tmp_path))
    with pytest.raises(DataFormatError, match=r"rec\.txt:21: expected 6 numbers"):
        run_pipeline(pipe, tmp_path / "out", input_path=data / "rec.txt", units="cm")
    assert not (tmp_path / "out").exists()
    pipe = load_pipeline(_pipeline(tmp_path), ["read_tracker.on_error=skip"])
    report = run_pipeline(pipe, tmp_path / "out", input_path=data / "rec.txt", units="cm")
    assert report.result["n_skipped_lines"] == 1 and report.result["n_points"] == 40


def test_step_params_validated(tmp_path):
    path = _pipeline(tmp_path, extra="")
    with pytest.raises(ConfigError, match=r"p\.yaml:\d+: steps\.0\.units"):
        load_pipeline(path, ["read_tracker.units=furlong"])
    with pytest.raises(ConfigError, match=r"sensor_offset_m"):
        load_pipeline(path, ["read_tracker.sensor_offset_m=[0, 0]"])
    with pytest.raises(ConfigError, match="unknown key"):
        load_pipeline(path, ["read_tracker.colour=red"])


def test_step_needs_input(tmp_path):
    pipe = load_pipeline(_pipeline(tmp_path))
    with pytest.raises(ConfigError, match="no input"):
        run_pipeline(pipe, tmp_path / "out")
