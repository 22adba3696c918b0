"""Issue 10, defect 2: PCD headers (all three encodings) are checked before Open3D reads them."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from pointshape.cloud import to_cloud
from pointshape.errors import DataFormatError
from pointshape.io.clouds import read_cloud, write_cloud

from .conftest import PY, ROOT, cli_env

COMPRESSED = ROOT / "datasets/pcl/noisy_slice_displaced.pcd"


def _edit(src, dst, old: bytes, new: bytes):
    data = src.read_bytes()
    assert old in data, old
    dst.write_bytes(data.replace(old, new, 1))
    return dst


def test_wrong_points_in_binary_compressed_segfaulted(tmp_path):
    """POINTS 99999999 in a binary_compressed file: exit 139 and a staging folder left."""
    (tmp_path / "in").mkdir()
    bad = _edit(COMPRESSED, tmp_path / "in" / "bad.pcd", b"POINTS 3782\n", b"POINTS 99999999\n")
    out = tmp_path / "work" / "run"
    proc = subprocess.run(
        [PY, "-m", "pointshape", "run", str(ROOT / "pipelines/cloud_shape.yaml")]
        + ["--input", str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        env=cli_env(),
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "bad.pcd" in proc.stderr and "POINTS 99999999" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "work").exists() or not any((tmp_path / "work").iterdir())


@pytest.mark.parametrize(
    "old,new,match",
    [
        (b"POINTS 3782\n", b"POINTS 4000\n", "POINTS 4000 differs from WIDTH"),
        (b"POINTS 3782\n", b"POINTS 99999999\n", "POINTS 99999999 differs"),
        (
            b"WIDTH 3782\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3782\n",
            b"WIDTH 4000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4000\n",
            "uncompressed size",
        ),
        (
            b"WIDTH 3782\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3782\n",
            b"WIDTH 99999999\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 99999999\n",
            "limit",
        ),
        (b"SIZE 4 4 4\n", b"SIZE 4 0 4\n", "SIZE"),
        (b"SIZE 4 4 4\n", b"SIZE 4 3 4\n", "SIZE"),
        (b"TYPE F F F\n", b"TYPE F X F\n", "TYPE"),
        (b"TYPE F F F\n", b"TYPE F F I\n", "TYPE|no points"),
        (b"COUNT 1 1 1\n", b"COUNT 1 0 1\n", "COUNT"),
        (b"COUNT 1 1 1\n", b"COUNT 1 1\n", "COUNT"),
        (b"WIDTH 3782\n", b"WIDTH 0\n", "WIDTH"),
        (b"WIDTH 3782\n", b"WIDTH -5\n", "WIDTH"),
        (b"HEIGHT 1\n", b"HEIGHT x\n", "HEIGHT"),
        (b"FIELDS x y z\n", b"FIELDS x y\n", "FIELDS|SIZE"),
        (b"DATA binary_compressed\n", b"DATA zip\n", "DATA"),
    ],
)
def test_bad_header_fields_are_format_errors(tmp_path, old, new, match):
    bad = _edit(COMPRESSED, tmp_path / "bad.pcd", old, new)
    with pytest.raises(DataFormatError, match=match):
        read_cloud(bad)


def test_compressed_size_beyond_the_file_is_an_error(tmp_path):
    data = COMPRESSED.read_bytes()
    i = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    bad = tmp_path / "bad.pcd"
    bad.write_bytes(data[: i + len(data[i:]) // 2])  # half the compressed body is missing
    with pytest.raises(DataFormatError, match="compressed"):
        read_cloud(bad)


def test_shipped_compressed_cloud_still_reads():
    assert read_cloud(COMPRESSED).point.positions.shape == (3782, 3)


@pytest.mark.parametrize("old,new", [(b"WIDTH 50\n", b"WIDTH 0\n"), (b"SIZE 8 8 8", b"SIZE 8 0 8")])
def test_binary_and_ascii_headers_are_checked_too(tmp_path, old, new):
    pts = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    good = write_cloud(tmp_path / "c.pcd", to_cloud(pts))
    bad = _edit(good, tmp_path / "bad.pcd", old, new)
    with pytest.raises(DataFormatError):
        read_cloud(bad)
