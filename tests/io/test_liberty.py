"""Liberty ASCII and binary: writer format, round trips, every bad input, skip mode."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pointshape.errors import ConfigError, DataFormatError, PointshapeError
from pointshape.io import liberty
from pointshape.io.liberty import (
    read_liberty_ascii,
    read_liberty_binary,
    write_liberty_ascii,
    write_liberty_binary,
)
from pointshape.io.recording import TrackerRecording

# Tolerances in one place: the writer's resolution in each unit (half a last digit).
POS_TOL_M = {"cm": 0.5e-4 * 0.01, "in": 0.5e-4 * 0.0254, "m": 0.5e-4}
ANGLE_TOL_DEG = 0.5e-3
FLOAT32_REL = 1e-6

ROOT = Path(__file__).resolve().parents[2]
FASTRAK = ROOT / "datasets" / "polhemus_fastrak_wrist" / "user1_cup0.traj"
STATIONS = {1: "thumb", 2: "index"}


def make_recording(
    n_frames: int = 20, stations=(1, 2), seed: int = 0, rate: float = 15.0
) -> TrackerRecording:
    rng = np.random.default_rng(seed)
    ns = len(stations)
    n = n_frames * ns
    return TrackerRecording(
        station=np.tile(np.asarray(stations), n_frames),
        position=rng.uniform(-0.5, 0.5, (n, 3)),
        euler_deg=np.column_stack(
            [rng.uniform(-179, 179, n), rng.uniform(-89, 89, n), rng.uniform(-179, 179, n)]
        ),
        time=np.repeat(np.arange(n_frames) / rate, ns),
        frame=np.repeat(np.arange(n_frames), ns),
    )


def write(tmp_path: Path, data: bytes, name: str = "rec.txt") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


GOOD = (
    b"01   1.0000   2.0000   3.0000  10.000  20.000  30.000\r\n"
    b"02   4.0000   5.0000   6.0000  40.000  50.000  60.000\r\n"
)


# --------------------------------------------------------------------------- writer


def test_write_ascii_exact_device_lines(tmp_path):
    rec = TrackerRecording(
        station=np.array([1, 2]),
        position=np.array([[0.1, -0.2, 0.3], [-0.01234567, 0.0, 1.5]]),
        euler_deg=np.array([[10.0, -20.0, 30.5], [-179.9994, 0.0, 90.0]]),
        time=np.zeros(2),
        frame=np.zeros(2, dtype=int),
    )
    path = write_liberty_ascii(tmp_path / "a.txt", rec, units="cm")
    assert path.read_bytes() == (
        b"01    10.0000  -20.0000   30.0000    10.000   -20.000    30.500\r\n"
        b"02    -1.2346    0.0000  150.0000  -179.999     0.000    90.000\r\n"
    )


def test_write_ascii_inches_and_output_list(tmp_path):
    rec = make_recording(2)
    path = write_liberty_ascii(tmp_path / "a.txt", rec, units="in", output_list=(2, 4, 8, 9, 1))
    lines = path.read_bytes().split(b"\r\n")
    assert lines[-1] == b"" and len(lines) == 5
    fields = lines[2].split()
    assert len(fields) == 1 + 3 + 3 + 1 + 1
    assert float(fields[1]) == pytest.approx(rec.position[2, 0] / 0.0254, abs=1e-4)
    assert fields[7:] == [b"67", b"1"]  # timestamp ms of frame 1 at 15 Hz, frame count


def test_write_binary_record_layout(tmp_path):
    rec = make_recording(1)
    data = write_liberty_binary(tmp_path / "a.bin", rec, units="cm").read_bytes()
    assert len(data) == 2 * (8 + 24)
    magic, station, command, error, reserved, size = struct.unpack_from("<2sBBBBH", data, 0)
    assert (magic, station, command, error, reserved, size) == (b"LY", 1, ord("P"), 0, 0, 24)
    values = struct.unpack_from("<6f", data, 8)
    np.testing.assert_allclose(values[:3], rec.position[0] * 100, rtol=FLOAT32_REL)
    np.testing.assert_allclose(values[3:], rec.euler_deg[0], rtol=FLOAT32_REL)
    assert struct.unpack_from("<2sB", data, 32) == (b"LY", 2)


def test_writer_rejects_bad_output_list(tmp_path):
    with pytest.raises(ConfigError, match="unknown item"):
        write_liberty_ascii(tmp_path / "a.txt", make_recording(1), output_list=(2, 4, 5))
    with pytest.raises(ConfigError, match="position"):
        write_liberty_ascii(tmp_path / "a.txt", make_recording(1), output_list=(4, 1))


# --------------------------------------------------------------------------- ASCII reader


def test_read_ascii_smoke_and_shapes(tmp_path):
    rec = read_liberty_ascii(write(tmp_path, GOOD), "cm", sample_rate_hz=15)
    assert len(rec) == 2
    assert rec.position.shape == (2, 3) and rec.euler_deg.shape == (2, 3)
    assert rec.station.tolist() == [1, 2] and rec.frame.tolist() == [0, 0]
    np.testing.assert_allclose(rec.position, [[0.01, 0.02, 0.03], [0.04, 0.05, 0.06]])
    np.testing.assert_allclose(rec.euler_deg, [[10, 20, 30], [40, 50, 60]])
    assert rec.source == tmp_path / "rec.txt" and rec.n_skipped == 0


@pytest.mark.parametrize("units", ["cm", "in", "m"])
def test_ascii_round_trip(tmp_path, units):
    rec = make_recording(50)
    path = write_liberty_ascii(tmp_path / "a.txt", rec, units=units)
    got = read_liberty_ascii(path, units, stations=STATIONS, sample_rate_hz=15)
    np.testing.assert_allclose(got.position, rec.position, rtol=0, atol=POS_TOL_M[units])
    np.testing.assert_allclose(got.euler_deg, rec.euler_deg, rtol=0, atol=ANGLE_TOL_DEG)
    np.testing.assert_array_equal(got.station, rec.station)
    np.testing.assert_array_equal(got.frame, rec.frame)
    np.testing.assert_allclose(got.time, rec.time, atol=1e-12)


def test_units_scale_positions(tmp_path):
    path = write(tmp_path, GOOD)
    cm = read_liberty_ascii(path, "cm", sample_rate_hz=15).position
    inch = read_liberty_ascii(path, "in", sample_rate_hz=15).position
    np.testing.assert_allclose(inch, cm * 2.54)


def test_units_must_be_explicit(tmp_path):
    with pytest.raises(ConfigError, match="units"):
        read_liberty_ascii(write(tmp_path, GOOD), None, sample_rate_hz=15)
    with pytest.raises(ConfigError, match="unknown length unit"):
        read_liberty_ascii(write(tmp_path, GOOD), "furlong", sample_rate_hz=15)


def test_sample_rate_needed_without_timestamps(tmp_path):
    with pytest.raises(ConfigError, match="sample_rate_hz"):
        read_liberty_ascii(write(tmp_path, GOOD), "cm")
    with pytest.raises(ConfigError, match="positive"):
        read_liberty_ascii(write(tmp_path, GOOD), "cm", sample_rate_hz=0)


def test_flags_and_station_spellings(tmp_path):
    data = (
        b"1A  1.0 2.0 3.0 10 20 30\r\n2 1.0 2.0 3.0 10 20 30\r\n01 1 2 3 4 5 6\r\n 2B 1 2 3 4 5 6\n"
    )
    rec = read_liberty_ascii(write(tmp_path, data), "cm", sample_rate_hz=10)
    assert rec.station.tolist() == [1, 2, 1, 2]
    assert rec.frame.tolist() == [0, 0, 1, 1]
    np.testing.assert_allclose(rec.time, [0, 0, 0.1, 0.1])


def test_fixed_width_flag_letters_mixed(tmp_path):
    rec = make_recording(30)
    path = write_liberty_ascii(tmp_path / "a.txt", rec, units="cm")
    data = bytearray(path.read_bytes())
    width = data.index(b"\n") + 1
    data[2 + 5 * width] = ord("E")  # the device's flag column, line 6
    got = read_liberty_ascii(write(tmp_path, bytes(data), "b.txt"), "cm", sample_rate_hz=15)
    np.testing.assert_allclose(got.position, rec.position, atol=POS_TOL_M["cm"])


def test_frames_by_station_repeat(tmp_path):
    # frame 1 lacks station 2; frame 2 lacks station 1
    data = b"1 0 0 0 0 0 0\n2 0 0 0 0 0 0\n1 0 0 0 0 0 0\n2 0 0 0 0 0 0\n2 0 0 0 0 0 0\n"
    rec = read_liberty_ascii(write(tmp_path, data), "cm", sample_rate_hz=2)
    assert rec.frame.tolist() == [0, 0, 1, 1, 2]
    np.testing.assert_allclose(rec.time, [0, 0, 0.5, 0.5, 1.0])


def test_timestamp_frame_count_and_quaternion(tmp_path):
    rec = make_recording(10, rate=30.0)
    path = write_liberty_ascii(tmp_path / "a.txt", rec, "cm", output_list=(2, 7, 8, 9, 1))
    got = read_liberty_ascii(path, "cm", output_list=(2, 7, 8, 9, 1))
    # quaternions written with 6 decimals: the rotation agrees to ~1e-4 rad
    dq = Rotation.from_euler("ZYX", got.euler_deg, degrees=True).inv() * Rotation.from_euler(
        "ZYX", rec.euler_deg, degrees=True
    )
    assert np.degrees(dq.magnitude()).max() < 0.01
    np.testing.assert_allclose(got.time, np.round(rec.time * 1000) / 1000)
    np.testing.assert_array_equal(got.frame, rec.frame)


def test_frame_count_without_timestamp_uses_rate(tmp_path):
    data = b"1 0 0 0 0 0 0 100\n2 0 0 0 0 0 0 100\n1 0 0 0 0 0 0 104\n2 0 0 0 0 0 0 104\n"
    rec = read_liberty_ascii(
        write(tmp_path, data), "cm", output_list=(2, 4, 9, 1), sample_rate_hz=240
    )
    assert rec.frame.tolist() == [0, 0, 1, 1]
    np.testing.assert_allclose(rec.time, [0, 0, 4 / 240, 4 / 240])


def test_euler_quaternion_conversions_inverse():
    e = np.array([[30.0, -20.0, 10.0], [0.0, 0.0, 0.0], [-170.0, 80.0, 179.0]])
    q = liberty.quaternion_from_euler_deg(e)
    assert q.shape == (3, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    np.testing.assert_allclose(q[1], [1, 0, 0, 0])
    np.testing.assert_allclose(liberty.euler_deg_from_quaternion(q), e, atol=1e-9)
    # 90 deg azimuth = rotation about z: w = x... = cos(45), z = sin(45)
    np.testing.assert_allclose(
        liberty.quaternion_from_euler_deg([[90, 0, 0]])[0], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)]
    )


def test_general_path_variable_width(tmp_path):
    data = (
        b"1 1.5 -2.25 3 10 20 30\r\n2  1e-2 2.0 +3.0 1.5 -2 3\r\n"
        b"1\t0.5 0 0 0 0 0\r\n2 7 8 9 1 2 3"
    )  # tabs, exponent, no final CR LF
    rec = read_liberty_ascii(write(tmp_path, data), "m", sample_rate_hz=1)
    np.testing.assert_allclose(
        rec.position, [[1.5, -2.25, 3], [0.01, 2, 3], [0.5, 0, 0], [7, 8, 9]]
    )
    assert rec.frame.tolist() == [0, 0, 1, 1]


def test_fast_paths_agree_with_line_by_line(tmp_path):
    rec = make_recording(40, seed=3)
    data = write_liberty_ascii(tmp_path / "a.txt", rec, "cm").read_bytes()
    layout = liberty._layout((2, 4, 1))
    n = data.count(b"\n")
    fixed = liberty._parse_fixed_width(data, layout, n)
    general = liberty._parse_general(data, layout)
    slow = liberty._parse_slow(data, 1, layout, Path("x"), None, "raise")
    assert fixed is not None and general is not None
    for st_, vals in (fixed, general):
        np.testing.assert_array_equal(st_, slow[0])
        np.testing.assert_array_equal(vals, slow[1])  # exactly the same doubles


def test_many_chunks(tmp_path, monkeypatch):
    monkeypatch.setattr(liberty, "CHUNK_LINES", 7)
    rec = make_recording(50)
    path = write_liberty_ascii(tmp_path / "a.txt", rec, "cm")
    data = bytearray(path.read_bytes())
    width = data.index(b"\n") + 1
    data[40 * width + 5] = ord("x")  # line 41, in the 6th chunk
    bad = write(tmp_path, bytes(data), "b.txt")
    with pytest.raises(DataFormatError, match=r"b\.txt:41: field 2 \(x\)"):
        read_liberty_ascii(bad, "cm", sample_rate_hz=15)
    got = read_liberty_ascii(bad, "cm", sample_rate_hz=15, on_error="skip")
    assert got.n_skipped == 1 and got.skipped_lines == [41] and len(got) == 99
    np.testing.assert_allclose(
        got.position, np.delete(rec.position, 40, axis=0), atol=POS_TOL_M["cm"]
    )


def test_real_fastrak_poses_round_trip(tmp_path):
    """Real tracker motion (FASTRAK wrist trajectory, CC0): poses survive both formats."""
    values = np.loadtxt(FASTRAK)
    poses = values.reshape(-1, 4, 4)
    assert poses.shape == (290, 4, 4)
    euler = Rotation.from_matrix(poses[:, :3, :3]).as_euler("ZYX", degrees=True)
    n = poses.shape[0]
    rec = TrackerRecording(
        station=np.ones(n, dtype=int),
        position=poses[:, :3, 3],
        euler_deg=euler,
        time=np.arange(n) / 100.0,
        frame=np.arange(n),
    )
    got = read_liberty_ascii(
        write_liberty_ascii(tmp_path / "a.txt", rec, "in"), "in", sample_rate_hz=100
    )
    np.testing.assert_allclose(got.position, rec.position, atol=POS_TOL_M["in"])
    np.testing.assert_allclose(got.euler_deg, euler, atol=ANGLE_TOL_DEG)
    np.testing.assert_allclose(got.time, rec.time, atol=1e-12)
    assert got.frame.tolist() == list(range(n))  # one station: every line a new frame
    gotb = read_liberty_binary(
        write_liberty_binary(tmp_path / "a.bin", rec, "cm"), "cm", sample_rate_hz=100
    )
    np.testing.assert_allclose(gotb.position, rec.position, rtol=FLOAT32_REL, atol=1e-9)
    # the wrist moves a metre or more over the table: positions span the table
    assert np.ptp(got.position, axis=0).max() > 0.5


# --------------------------------------------------------------------------- bad ASCII


@pytest.mark.parametrize(
    ("data", "line", "match"),
    [
        (GOOD + b"hello world\r\n", 3, "first field is not a station number"),
        (GOOD + b"03 1 2 3 4 5 6\r\n", 3, r"unknown station 3: .*1 \(thumb\), 2 \(index\)"),
        (b"01 1 2 3 4 5\r\n" + GOOD, 1, "expected 6 numbers after the station .* got 5"),
        (GOOD + b"02 1 2 3 4 5 6 7\r\n", 3, "expected 6 numbers .* got 7"),
        (GOOD + b"01 1 2 abc 4 5 6\r\n", 3, r"field 4 \(z\) is not a number"),
        (GOOD + b"01 1 2 3 nan 5 6\r\n", 3, r"field 5 \(azimuth\) is nan \(expected a finite"),
        (GOOD + b"01 1 2 3 4 5 inf\r\n", 3, r"field 7 \(roll\) is inf"),
        (GOOD + b"01 1 2 3 4 5 1e999\r\n", 3, r"roll\) is inf"),
        (GOOD + b"1AB 1 2 3 4 5 6\r\n", 3, "not a station number"),
        (GOOD + b"0 1 2 3 4 5 6\r\n", 3, "station 0 is not a station number"),
        (GOOD + b"01 1 2 3 4 5 \xff\r\n", 3, "not ASCII"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path, data, line, match):
    path = write(tmp_path, data)
    with pytest.raises(DataFormatError, match=match) as info:
        read_liberty_ascii(path, "cm", stations=STATIONS, sample_rate_hz=15)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")


def test_bad_line_in_device_file_found_exactly(tmp_path):
    rec = make_recording(100)
    data = bytearray(write_liberty_ascii(tmp_path / "a.txt", rec, "cm").read_bytes())
    width = data.index(b"\n") + 1
    data[150 * width + 12] = ord("?")  # line 151
    with pytest.raises(DataFormatError) as info:
        read_liberty_ascii(write(tmp_path, bytes(data), "b.txt"), "cm", sample_rate_hz=15)
    assert info.value.line == 151 and "is not a number" in info.value.message


@pytest.mark.parametrize("data", [b"", b"   \r\n\r\n"])
def test_empty_file(tmp_path, data):
    with pytest.raises(DataFormatError, match="empty file") as info:
        read_liberty_ascii(write(tmp_path, data), "cm", sample_rate_hz=15)
    assert info.value.path == str(tmp_path / "rec.txt")


def test_missing_file(tmp_path):
    with pytest.raises(DataFormatError, match="no such file"):
        read_liberty_ascii(tmp_path / "nope.txt", "cm", sample_rate_hz=15)
    with pytest.raises(DataFormatError, match="folder"):
        read_liberty_ascii(tmp_path, "cm", sample_rate_hz=15)


def test_one_sensor_only(tmp_path):
    data = b"01 1 2 3 4 5 6\r\n01 1 2 3 4 5 6\r\n"
    with pytest.raises(DataFormatError, match=r"station 2 \(index\) missing") as info:
        read_liberty_ascii(write(tmp_path, data), "cm", stations=STATIONS, sample_rate_hz=15)
    assert "only station 1 (thumb)" in str(info.value)
    # without the expectation of two stations, it reads
    assert len(read_liberty_ascii(write(tmp_path, data), "cm", sample_rate_hz=15)) == 2


def test_skip_counts_bad_lines(tmp_path):
    data = (
        GOOD
        + b"hello\r\n"
        + b"01 1 2 3 nan 5 6\r\n"
        + b"03 1 2 3 4 5 6\r\n"
        + b"02 1 2 3\r\n"
        + GOOD
    )
    rec = read_liberty_ascii(
        write(tmp_path, data), "cm", stations=STATIONS, on_error="skip", sample_rate_hz=15
    )
    assert rec.n_skipped == 4 and rec.skipped_lines == [3, 4, 5, 6]
    assert len(rec) == 4 and rec.frame.tolist() == [0, 0, 1, 1]


def test_skip_with_everything_bad(tmp_path):
    with pytest.raises(DataFormatError, match="all 2 lines were skipped"):
        read_liberty_ascii(write(tmp_path, b"x\r\ny\r\n"), "cm", on_error="skip", sample_rate_hz=15)


def test_bad_options(tmp_path):
    path = write(tmp_path, GOOD)
    with pytest.raises(ConfigError, match="on_error"):
        read_liberty_ascii(path, "cm", on_error="ignore", sample_rate_hz=15)
    with pytest.raises(ConfigError, match="Euler"):
        read_liberty_ascii(path, "cm", output_list=(2, 1), sample_rate_hz=15)
    with pytest.raises(ConfigError, match="twice"):
        read_liberty_ascii(path, "cm", output_list=(2, 4, 4), sample_rate_hz=15)


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(st.binary(max_size=400))
def test_arbitrary_bytes_raise_only_pointshape_errors(tmp_path, data):
    path = write(tmp_path, data, "fuzz.txt")
    for on_error in ("raise", "skip"):
        try:
            rec = read_liberty_ascii(path, "cm", on_error=on_error, sample_rate_hz=15)
        except PointshapeError:
            continue
        assert np.isfinite(rec.position).all() and len(rec) > 0


_LINE = st.builds(
    lambda s, f, vals: f"{s:02d}{f}" + "".join(f" {v:9.4f}" for v in vals) + "\r\n",
    st.integers(1, 3),
    st.sampled_from([" ", "A"]),
    st.lists(st.floats(-999, 999, allow_nan=False), min_size=6, max_size=6),
)


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(_LINE, min_size=1, max_size=12),
    st.integers(0, 10_000),
    st.sampled_from(list(b" -+.0123456789eA\t\r\n,x")),
)
def test_fast_paths_never_disagree_with_slow_path(tmp_path, lines, where, byte):
    """Mutate one byte of a device-like file: whatever the fast paths accept, they read
    exactly as the line-by-line parser does."""
    data = bytearray("".join(lines).encode())
    data[where % len(data)] = byte
    data = bytes(data) if bytes(data).endswith(b"\n") else bytes(data) + b"\n"
    layout = liberty._layout((2, 4, 1))
    path = Path("x")
    slow = liberty._parse_slow(data, 1, layout, path, None, "skip")
    for fast in (
        liberty._parse_fixed_width(data, layout, data.count(b"\n")),
        liberty._parse_general(data, layout),
    ):
        if fast is None:
            continue
        loc = np.arange(1, fast[0].shape[0] + 1)
        screened = liberty._screen(path, layout, fast[0], fast[1], loc, None, "skip", False)
        assert slow[3] == screened[3]  # the same lines skipped
        for a, b in zip(screened[:3], slow[:3], strict=True):
            np.testing.assert_array_equal(a, b)  # the same stations, doubles, line numbers


# --------------------------------------------------------------------------- binary


def test_binary_round_trip_with_timestamps(tmp_path):
    rec = make_recording(25, rate=240.0)
    items = (2, 4, 8, 9)
    path = write_liberty_binary(tmp_path / "a.bin", rec, "in", output_list=items)
    assert len(path.read_bytes()) == len(rec) * (8 + 24 + 8)
    got = read_liberty_binary(path, "in", output_list=items, stations=STATIONS)
    np.testing.assert_allclose(got.position, rec.position, rtol=FLOAT32_REL, atol=1e-9)
    np.testing.assert_allclose(got.euler_deg, rec.euler_deg, rtol=FLOAT32_REL)
    np.testing.assert_array_equal(got.frame, rec.frame)
    np.testing.assert_allclose(got.time, np.round(rec.time * 1000) / 1000)


def _binary(tmp_path, n_frames=3):
    return write_liberty_binary(tmp_path / "a.bin", make_recording(n_frames), "cm").read_bytes()


def test_binary_bad_magic(tmp_path):
    data = bytearray(_binary(tmp_path))
    data[64:66] = b"XX"
    with pytest.raises(DataFormatError, match="bad record start b'XX': expected b'LY'") as info:
        read_liberty_binary(write(tmp_path, bytes(data), "b.bin"), "cm", sample_rate_hz=15)
    assert info.value.offset == 64 and "(byte 64)" in str(info.value)


def test_binary_truncated(tmp_path):
    data = _binary(tmp_path)[:-5]
    with pytest.raises(
        DataFormatError, match="truncated record: 27 bytes left, expected 32"
    ) as info:
        read_liberty_binary(write(tmp_path, data, "b.bin"), "cm", sample_rate_hz=15)
    assert info.value.offset == 5 * 32
    with pytest.raises(DataFormatError, match="truncated record header"):
        read_liberty_binary(
            write(tmp_path, _binary(tmp_path) + b"LY", "c.bin"), "cm", sample_rate_hz=15
        )


def test_binary_size_mismatch(tmp_path):
    data = _binary(tmp_path)
    with pytest.raises(DataFormatError, match="payload size 24 bytes does not match") as info:
        read_liberty_binary(
            write(tmp_path, data, "b.bin"), "cm", output_list=(2, 7), sample_rate_hz=15
        )
    assert info.value.offset == 0


def test_binary_nan_and_unknown_station(tmp_path):
    data = bytearray(_binary(tmp_path))
    data[32 + 8 : 32 + 12] = struct.pack("<f", float("nan"))
    with pytest.raises(DataFormatError, match=r"field 2 \(x\) is nan") as info:
        read_liberty_binary(write(tmp_path, bytes(data), "b.bin"), "cm", sample_rate_hz=15)
    assert info.value.offset == 32
    data = bytearray(_binary(tmp_path))
    data[2] = 7
    with pytest.raises(DataFormatError, match="unknown station 7"):
        read_liberty_binary(
            write(tmp_path, bytes(data), "c.bin"), "cm", stations=STATIONS, sample_rate_hz=15
        )


def test_binary_skip_resyncs(tmp_path):
    good = _binary(tmp_path, 4)
    data = good[:64] + b"\x00garbage" + good[64:]
    rec = read_liberty_binary(
        write(tmp_path, data, "b.bin"), "cm", on_error="skip", sample_rate_hz=15
    )
    assert len(rec) == 8 and rec.n_skipped == 1 and rec.skipped_lines == [64]


def test_binary_empty(tmp_path):
    with pytest.raises(DataFormatError, match="empty file"):
        read_liberty_binary(write(tmp_path, b"", "b.bin"), "cm", sample_rate_hz=15)
