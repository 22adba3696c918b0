"""Image files: reading with clear errors, stereo pairs, disparity maps (PNG, npy, PFM)."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import DataFormatError, InputError
from pointshape.io.images import (
    disparity_to_color,
    find_stereo_pairs,
    read_disparity,
    read_image,
    read_pfm,
    read_stereo_pair,
    side_by_side,
    write_image,
    write_pfm,
)


@pytest.fixture
def samples(datasets):
    return datasets / "opencv_samples"


def test_read_image_smoke_and_modes(samples):
    color = read_image(samples / "left01.jpg")
    gray = read_image(samples / "left01.jpg", "gray")
    assert color.shape == (480, 640, 3) and color.dtype == np.uint8
    assert gray.shape == (480, 640) and gray.dtype == np.uint8
    aloe = read_image(samples / "aloeL.jpg")
    assert aloe.shape == (1110, 1282, 3)


def test_read_image_missing_names_file(tmp_path):
    path = tmp_path / "nope.png"
    with pytest.raises(DataFormatError, match="nope.png: image not found") as info:
        read_image(path)
    assert info.value.path == str(path)


@pytest.mark.parametrize(
    "content, message", [(b"", "empty"), (b"not an image at all", "cannot decode")]
)
def test_read_image_unreadable(tmp_path, content, message):
    path = tmp_path / "broken.png"
    path.write_bytes(content)
    with pytest.raises(DataFormatError, match=message):
        read_image(path)


def test_read_image_folder_and_bad_mode(tmp_path):
    with pytest.raises(DataFormatError, match="got a folder"):
        read_image(tmp_path)
    with pytest.raises(InputError, match="mode"):
        read_image(tmp_path / "x.png", mode="rgb")  # type: ignore[arg-type]


def test_write_image_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    path = write_image(tmp_path / "sub" / "a.png", img)
    np.testing.assert_array_equal(read_image(path), img)
    img16 = rng.integers(0, 65536, (5, 7), dtype=np.uint16)
    np.testing.assert_array_equal(
        read_image(write_image(tmp_path / "b.png", img16), "unchanged"), img16
    )


def test_write_image_bad_input(tmp_path):
    with pytest.raises(InputError, match="dtype float64"):
        write_image(tmp_path / "a.png", np.zeros((4, 4)))
    with pytest.raises(InputError, match="suffix"):
        write_image(tmp_path / "a.xyz", np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError, match="shape"):
        write_image(tmp_path / "a.png", np.zeros(4, np.uint8))


def test_read_stereo_pair_size_mismatch(tmp_path, samples):
    small = write_image(tmp_path / "small.png", np.zeros((10, 12), np.uint8))
    left, right = read_stereo_pair(samples / "left01.jpg", samples / "right01.jpg")
    assert left.shape == right.shape == (480, 640, 3)
    with pytest.raises(DataFormatError, match=r"640x480.*12x10"):
        read_stereo_pair(samples / "left01.jpg", small)


def test_find_stereo_pairs(samples, tmp_path):
    pairs, unmatched = find_stereo_pairs(samples)
    assert len(pairs) == 13
    assert unmatched == []
    assert [p[0].name for p in pairs[:2]] == ["left01.jpg", "left02.jpg"]
    assert all(p[0].name[4:] == p[1].name[5:] for p in pairs)
    # numbers compare as integers; an image without a partner is reported
    for name in ("left1.png", "right01.png", "left_2.png", "right7.png"):
        write_image(tmp_path / name, np.zeros((4, 4), np.uint8))
    pairs, unmatched = find_stereo_pairs(tmp_path)
    assert [(a.name, b.name) for a, b in pairs] == [("left1.png", "right01.png")]
    assert unmatched == ["left_2.png", "right7.png"]


def test_find_stereo_pairs_errors(tmp_path):
    with pytest.raises(DataFormatError, match="no stereo pairs found"):
        find_stereo_pairs(tmp_path)
    with pytest.raises(DataFormatError, match="expected a folder"):
        find_stereo_pairs(tmp_path / "missing")


def test_read_disparity_png_zero_is_unknown(samples):
    raw = read_image(samples / "aloeGT.png", "unchanged")
    disp = read_disparity(samples / "aloeGT.png")
    assert disp.shape == raw.shape == (1110, 1282) and disp.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(disp), raw == 0)
    # SOURCE.md: 3.5 % unknown, known values 43..211, median 59
    assert 0.03 < np.isnan(disp).mean() < 0.04
    assert np.nanmin(disp) == 43 and np.nanmax(disp) == 211 and np.nanmedian(disp) == 59
    np.testing.assert_allclose(read_disparity(samples / "aloeGT.png", scale=4.0), disp / 4)


def test_read_disparity_npy_npz_pfm(tmp_path):
    arr = np.array([[1.5, np.inf], [np.nan, 4.0]], np.float32)
    np.save(tmp_path / "d.npy", arr)
    np.savez(tmp_path / "d.npz", arr)
    write_pfm(tmp_path / "d.pfm", arr)
    for name in ("d.npy", "d.npz", "d.pfm"):
        d = read_disparity(tmp_path / name)
        np.testing.assert_array_equal(np.isnan(d), [[False, True], [True, False]])
        assert d[0, 0] == 1.5 and d[1, 1] == 4.0


def test_read_pfm_known_bytes(tmp_path):
    # big-endian (positive scale), rows stored bottom first: the file's first row is the
    # image's last row
    raster = np.array([[3.0, 4.0], [1.0, 2.0]], ">f4").tobytes()
    (tmp_path / "be.pfm").write_bytes(b"Pf\n2 2\n1.0\n" + raster)
    np.testing.assert_array_equal(read_pfm(tmp_path / "be.pfm"), [[1.0, 2.0], [3.0, 4.0]])


def test_read_pfm_errors(tmp_path):
    (tmp_path / "t.pfm").write_bytes(b"Pf\n4 4\n-1.0\n" + b"\0" * 10)
    with pytest.raises(DataFormatError, match="truncated"):
        read_pfm(tmp_path / "t.pfm")
    (tmp_path / "m.pfm").write_bytes(b"P5\n4 4\n255\n")
    with pytest.raises(DataFormatError, match="not a PFM"):
        read_pfm(tmp_path / "m.pfm")


def test_read_disparity_errors(tmp_path):
    with pytest.raises(DataFormatError, match="unknown disparity file type"):
        read_disparity(tmp_path / "d.txt")
    with pytest.raises(DataFormatError, match="not found"):
        read_disparity(tmp_path / "d.png")
    with pytest.raises(InputError, match="scale"):
        read_disparity(tmp_path / "d.png", scale=0)
    np.save(tmp_path / "bad.npy", np.zeros((2, 2, 2)))
    with pytest.raises(DataFormatError, match="2-D"):
        read_disparity(tmp_path / "bad.npy")
    write_image(
        tmp_path / "c.png",
        np.dstack(
            [np.zeros((3, 3), np.uint8), np.ones((3, 3), np.uint8), np.zeros((3, 3), np.uint8)]
        ),
    )
    with pytest.raises(DataFormatError, match="single-channel"):
        read_disparity(tmp_path / "c.png")


def test_disparity_to_color():
    d = np.array([[np.nan, 1.0], [5.0, -1.0]], np.float32)
    img = disparity_to_color(d, max_disparity=5.0)
    assert img.shape == (2, 2, 3) and img.dtype == np.uint8
    assert (img[0, 0] == 0).all() and (img[1, 1] == 0).all()
    assert img[1, 0].any()
    with pytest.raises(InputError):
        disparity_to_color(np.zeros(3))


def test_side_by_side_lines():
    left = np.zeros((40, 10), np.uint8)
    out = side_by_side(left, left, lines=4)
    assert out.shape == (40, 20, 3)
    assert (out[5, :, 1] == 255).all()  # line at (0 + 0.5) * 40 / 4 = 5, across both halves
    assert not out[0].any()
    with pytest.raises(InputError):
        side_by_side(left, np.zeros((39, 10), np.uint8))
