"""Tracker CSV: header handling, round trip, bad rows, skip mode."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import DataFormatError
from pointshape.io.recording import TrackerRecording
from pointshape.io.tracker_csv import read_tracker_csv, write_tracker_csv

STATIONS = {1: "thumb", 2: "index"}
HEADER = "time,station,x,y,z,azimuth,elevation,roll\n"


def write(tmp_path, text, name="rec.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_smoke_and_units(tmp_path):
    text = HEADER + "10.0,1,1,2,3,10,20,30\n10.0,2,4,5,6,40,50,60\n10.5,1,0,0,0,0,0,0\n"
    rec = read_tracker_csv(write(tmp_path, text), "cm")
    assert len(rec) == 3 and rec.position.shape == (3, 3) and rec.euler_deg.shape == (3, 3)
    np.testing.assert_allclose(rec.position[1], [0.04, 0.05, 0.06])
    np.testing.assert_allclose(rec.time, [0, 0, 0.5])
    assert rec.station.tolist() == [1, 2, 1] and rec.frame.tolist() == [0, 0, 1]
    np.testing.assert_allclose(
        read_tracker_csv(write(tmp_path, text), "in").position[1], [0.1016, 0.127, 0.1524]
    )


def test_header_any_order_any_case_extra_columns(tmp_path):
    text = "Roll, ELEVATION ,azimuth,Z,y,X,Station,TIME,comment\n30,20,10,3,2,1,2,0.0,hello\n"
    rec = read_tracker_csv(write(tmp_path, text), "m")
    np.testing.assert_allclose(rec.position, [[1, 2, 3]])
    np.testing.assert_allclose(rec.euler_deg, [[10, 20, 30]])
    assert rec.station.tolist() == [2]


def test_round_trip_with_frame_column(tmp_path):
    rng = np.random.default_rng(1)
    n = 30
    rec = TrackerRecording(
        station=np.tile([1, 2], n // 2),
        position=rng.normal(0, 0.2, (n, 3)),
        euler_deg=rng.uniform(-90, 90, (n, 3)),
        time=np.repeat(np.arange(n // 2) / 15, 2),
        frame=np.repeat(np.arange(n // 2), 2),
    )
    path = write_tracker_csv(tmp_path / "r.csv", rec, units="cm")
    got = read_tracker_csv(path, "cm", stations=STATIONS)
    np.testing.assert_allclose(got.position, rec.position, atol=0.5e-6 * 0.01)
    np.testing.assert_allclose(got.euler_deg, rec.euler_deg, atol=0.5e-4)
    np.testing.assert_array_equal(got.frame, rec.frame)
    np.testing.assert_allclose(got.time, rec.time, atol=1e-6)


def test_missing_column_is_named(tmp_path):
    text = "time,station,x,y,z,azimuth,elevation\n0,1,0,0,0,0,0\n"
    with pytest.raises(DataFormatError, match=r"missing column 'roll': the header has") as info:
        read_tracker_csv(write(tmp_path, text), "cm")
    assert info.value.line == 1
    with pytest.raises(DataFormatError, match="missing columns 'x', 'y'"):
        read_tracker_csv(write(tmp_path, "time,station,z,azimuth,elevation,roll\n"), "cm")


def test_duplicate_column(tmp_path):
    with pytest.raises(DataFormatError, match="column 'x' appears twice"):
        read_tracker_csv(write(tmp_path, HEADER.strip() + ",X\n"), "cm")


@pytest.mark.parametrize(
    ("row", "match"),
    [
        ("0,1,1,2,3,4,5\n", r"expected 8 fields \(as the header: time, station, .*got 7"),
        ("0,1,1,2,abc,4,5,6\n", r"column 'z' is not a number"),
        ("0,1,1,2,3,nan,5,6\n", r"column 'azimuth' is nan \(expected a finite number\)"),
        ("0,1.5,1,2,3,4,5,6\n", r"column 'station' is 1.5 \(expected a station number"),
        ("0,3,1,2,3,4,5,6\n", r"unknown station 3: the device config has stations 1 \(thumb\)"),
    ],
)
def test_bad_rows_name_line(tmp_path, row, match):
    text = HEADER + "0,1,0,0,0,0,0,0\n0,2,0,0,0,0,0,0\n" + row
    path = write(tmp_path, text)
    with pytest.raises(DataFormatError, match=match) as info:
        read_tracker_csv(path, "cm", stations=STATIONS)
    assert info.value.line == 4 and str(info.value).startswith(f"{path}:4: ")


def test_empty_and_header_only(tmp_path):
    with pytest.raises(DataFormatError, match="empty file"):
        read_tracker_csv(write(tmp_path, ""), "cm")
    with pytest.raises(DataFormatError, match="no data rows") as info:
        read_tracker_csv(write(tmp_path, HEADER + "\n"), "cm")
    assert info.value.line == 1


def test_one_sensor_only(tmp_path):
    text = HEADER + "0,1,0,0,0,0,0,0\n1,1,0,0,0,0,0,0\n"
    with pytest.raises(DataFormatError, match=r"station 2 \(index\) missing"):
        read_tracker_csv(write(tmp_path, text), "cm", stations=STATIONS)


def test_skip_counts(tmp_path):
    text = (
        HEADER + "0,1,0,0,0,0,0,0\nnonsense\n0,2,0,0,0,0,0,0\n1,1,0,0,inf,0,0,0\n1,2,0,0,0,0,0,0\n"
    )
    rec = read_tracker_csv(write(tmp_path, text), "cm", on_error="skip")
    assert len(rec) == 3 and rec.n_skipped == 2 and rec.skipped_lines == [3, 5]


def test_not_utf8(tmp_path):
    path = tmp_path / "r.csv"
    path.write_bytes(HEADER.encode() + b"0,1,0,0,0,0,0,\xff\n")
    with pytest.raises(DataFormatError, match="not UTF-8") as info:
        read_tracker_csv(path, "cm")
    assert info.value.line == 2
