"""Issue 10, defects 8 and 9: size limits refused up front; one line, no library chatter."""

from __future__ import annotations

import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

from pointshape import limits
from pointshape.errors import ConfigError, DataFormatError
from pointshape.io.images import read_image

from .conftest import PY, ROOT, cli_env

STEREO = ROOT / "pipelines/stereo_depth.yaml"


def _png_header_only(width: int, height: int) -> bytes:
    """A PNG whose IHDR claims ``width`` x ``height`` and whose data is one tiny IDAT."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\x00" * 64))
        + chunk(b"IEND", b"")
    )


def test_huge_image_is_refused_before_decoding(tmp_path, monkeypatch):
    """A 10000 x 10000 stereo pair took 6.7 GB; the header is enough to refuse it."""
    import cv2

    p = tmp_path / "huge.png"
    p.write_bytes(_png_header_only(10_000, 10_000))

    def no_decoding(*args, **kwargs):
        raise AssertionError("the image was decoded")

    monkeypatch.setattr(cv2, "imdecode", no_decoding)
    with pytest.raises(
        DataFormatError,
        match=r"huge.png: .*100,000,000 pixels.*limit of "
        r"25,000,000.*POINTSHAPE_MAX_IMAGE_PIXELS",
    ):
        read_image(p)


def test_image_limit_is_configurable(tmp_path, monkeypatch):
    img = ROOT / "datasets/pcl_stereo/stereo_left.png"
    assert read_image(img).size > 0
    monkeypatch.setenv("POINTSHAPE_MAX_IMAGE_PIXELS", "1000")
    with pytest.raises(DataFormatError, match="limit of 1,000 pixels"):
        read_image(img)
    monkeypatch.setenv("POINTSHAPE_MAX_IMAGE_PIXELS", "0")  # 0: no limit
    assert read_image(img).size > 0
    monkeypatch.setenv("POINTSHAPE_MAX_IMAGE_PIXELS", "lots")
    with pytest.raises(ConfigError, match="POINTSHAPE_MAX_IMAGE_PIXELS='lots'"):
        read_image(img)


def test_every_limit_is_documented():
    doc = (ROOT / "docs/hardening.md").read_text()
    for lim in limits.LIMITS.values():
        assert lim.env in doc and f"{lim.default:,}" in doc, lim.name


def test_point_limit_on_tracker_files(tmp_path, monkeypatch):
    """2,000,000 tracker lines ran the shape step for minutes: refused at reading instead."""
    from pointshape.io.tracker import read_tracker

    rec = ROOT / "datasets/wine_bottle/recording.txt"
    monkeypatch.setenv("POINTSHAPE_MAX_TRACKER_RECORDS", "100")
    with pytest.raises(
        DataFormatError,
        match=r"recording.txt: .*limit of 100 records.*"
        r"POINTSHAPE_MAX_TRACKER_RECORDS",
    ):
        read_tracker(rec, units="cm")


@pytest.mark.parametrize("name", ["c.xyz", "c.ply", "c.pcd"])
def test_point_limit_on_cloud_files(tmp_path, monkeypatch, name):
    from pointshape.cloud import to_cloud
    from pointshape.io.clouds import read_cloud, write_cloud

    p = tmp_path / name
    write_cloud(p, to_cloud(np.random.default_rng(0).normal(size=(500, 3))))
    assert read_cloud(p).point.positions.shape[0] == 500
    monkeypatch.setenv("POINTSHAPE_MAX_CLOUD_POINTS", "100")
    with pytest.raises(DataFormatError, match="limit of 100 points per cloud file"):
        read_cloud(p)


def test_voxel_limit_for_fusion():
    with pytest.raises(DataFormatError, match="POINTSHAPE_MAX_VOXELS"):
        limits.check("voxels", 10**9, "the occupancy grid 1000 x 1000 x 1000")
    limits.check("voxels", 1000, "a small grid")


def _stereo_session(tmp_path, left_bytes: bytes | None = None):
    s = tmp_path / "session"
    shutil.copytree(ROOT / "datasets/pcl_stereo", s)
    if left_bytes is not None:
        (s / "stereo_left.png").write_bytes(left_bytes)
    return s


def _cli(*args, env=None):
    return subprocess.run(
        [PY, "-m", "pointshape", *map(str, args)],
        capture_output=True,
        text=True,
        env=env or cli_env(),
        timeout=120,
    )


def test_corrupt_png_gives_one_line_without_libpng_chatter(tmp_path):
    data = bytearray((ROOT / "datasets/pcl_stereo/stereo_left.png").read_bytes())
    data[200:260] = b"\x00" * 60
    session = _stereo_session(tmp_path, bytes(data))
    proc = _cli("run", STEREO, "--input", session, "--out", tmp_path / "out")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "stereo_left.png" in lines[0] and not proc.stdout.strip()


def test_bad_ply_gives_one_line_without_open3d_colour_codes(tmp_path, capsys):
    """Open3D's bindings print coloured warnings through sys.stdout beside our error."""
    from pointshape.cli import main
    from pointshape.cloud import to_cloud
    from pointshape.io.clouds import write_cloud

    (tmp_path / "in").mkdir()
    bad = write_cloud(
        tmp_path / "in" / "bad.ply", to_cloud(np.zeros((20, 3)) + np.arange(20)[:, None])
    )
    bad.write_bytes(b"qly" + bad.read_bytes()[3:])  # the magic broken: Open3D warns and reads 0
    code = main(["run", str(ROOT / "pipelines/cloud_shape.yaml"), "--input", str(bad)]
                + ["--out", str(tmp_path / "o")])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 2, err
    assert "\x1b[" not in out + err and "Open3D" not in out + err, out
    assert len(err.strip().splitlines()) == 1 and not out.strip()


@pytest.mark.parametrize(
    "name,text",
    [
        ("c.xyz", "1 2 3\nSECRET-TOKEN-abc 5 6\n"),
        ("rec.csv", "time,station,x,y,z,azimuth,elevation,roll\nSECRET-TOKEN-abc\n"),
        ("rec.txt", "01 1 2 3 4 5 6\nSECRET-TOKEN-abc 1 2 3 4 5 6\n"),
    ],
)
def test_rejected_line_content_is_not_echoed(tmp_path, name, text):
    """The error keeps the line number and what was expected, not the line itself."""
    from pointshape.io.clouds import read_cloud
    from pointshape.io.tracker import read_tracker

    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(DataFormatError) as info:
        read_cloud(p) if name.endswith(".xyz") else read_tracker(p, units="cm")
    msg = str(info.value)
    assert "SECRET" not in msg and ":2:" in msg and "expected" in msg, msg


def test_a_message_with_a_multiline_value_is_one_error_line(tmp_path, capsys):
    """Found by the fuzzer: a rig's T of 5 numbers printed its numpy repr over two lines."""
    import json

    from pointshape.cli import main

    session = _stereo_session(tmp_path)
    rig = json.loads((session / "rig.json").read_text())
    rig["T"] = [0.0, 0.0, 0.0, 0.0, 5.960464477539063e-08]
    (session / "rig.json").write_text(json.dumps(rig))
    code = main(["run", str(STEREO), "--input", str(session), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "rig.json" in lines[0] and "T of 3" in lines[0], err
