import numpy as np
import pytest

from pointshape.cloud import points_of, to_cloud
from pointshape.errors import DataFormatError
from pointshape.io.clouds import read_cloud, write_cloud


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".xyz"])
def test_write_read_roundtrip(tmp_path, suffix):
    pts = np.random.default_rng(0).normal(size=(50, 3))
    path = write_cloud(tmp_path / f"c{suffix}", to_cloud(pts))
    back = points_of(read_cloud(path))
    np.testing.assert_allclose(back, pts, atol=1e-5)
    assert not list(tmp_path.glob(".*tmp*")), "temporary file left behind"


def test_missing_file_raises_instead_of_empty_cloud(tmp_path):
    with pytest.raises(DataFormatError, match="file not found"):
        read_cloud(tmp_path / "nope.ply")


def test_unknown_suffix(tmp_path):
    p = tmp_path / "c.foo"
    p.write_text("1 2 3\n")
    with pytest.raises(DataFormatError, match="unknown point-cloud suffix '.foo'"):
        read_cloud(p)


def test_text_errors_name_the_line(tmp_path):
    p = tmp_path / "c.xyz"
    p.write_text("x y z\n1 2 3\n4 five 6\n")
    with pytest.raises(DataFormatError, match=r"c.xyz:3: expected three numbers"):
        read_cloud(p)
    p.write_text("1 2 3\n4 nan 6\n")
    with pytest.raises(DataFormatError, match=r":2: non-finite"):
        read_cloud(p)
    p.write_text("1 2\n")
    with pytest.raises(DataFormatError, match="at least 3 columns"):
        read_cloud(p)


def test_csv_with_header(tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("x,y,z\n1,2,3\n4,5,6\n")
    np.testing.assert_allclose(points_of(read_cloud(p)), [[1, 2, 3], [4, 5, 6]])


def test_ply_garbage_is_an_error(tmp_path):
    p = tmp_path / "c.ply"
    p.write_bytes(b"not a ply file at all")
    with pytest.raises(DataFormatError, match="no points"):
        read_cloud(p)


def test_pcd_keeps_multicolumn_attributes_as_columns(tmp_path):
    import open3d as o3d

    pts = np.zeros((4, 3))
    orient = np.arange(12, dtype=float).reshape(4, 3)
    write_cloud(tmp_path / "c.pcd", to_cloud(pts, orientation=orient))
    back = o3d.t.io.read_point_cloud(str(tmp_path / "c.pcd"))
    np.testing.assert_allclose(back.point["orientation_2"].numpy()[:, 0], orient[:, 2])


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_truncated_binary_file_is_an_error_not_garbage(tmp_path, suffix):
    # Open3D reads a truncated file without raising and fills the rest with whatever
    # memory held: the header's point count is checked against the data.
    whole = write_cloud(tmp_path / f"c{suffix}", to_cloud(np.ones((50, 3))))
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(whole.read_bytes()[:-10])
    with pytest.raises(DataFormatError, match=r"truncated: the header declares 50 points.*49"):
        read_cloud(cut)
    assert points_of(read_cloud(whole)).shape == (50, 3)


@pytest.mark.parametrize(
    ("name", "text"),
    [
        (
            "a.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n0 0 0\n1 1 1\n",
        ),
        (
            "a.pcd",
            "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
            "HEIGHT 1\nPOINTS 3\nDATA ascii\n0 0 0\n1 1 1\n",
        ),
    ],
)
def test_truncated_ascii_file_is_an_error(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    with pytest.raises(DataFormatError, match=r"declares 3 points \(rows\), the file holds 2"):
        read_cloud(tmp_path / name)


def test_tracker_recording_is_not_read_as_a_cloud(tmp_path, datasets):
    p = tmp_path / "rec.txt"
    p.write_bytes((datasets / "wine_bottle" / "recording.txt").read_bytes())
    with pytest.raises(DataFormatError, match="looks like a tracker recording"):
        read_cloud(p)
    # Seven numeric columns that are not station numbers are a cloud (e.g. x y z r g b a).
    q = tmp_path / "xyzrgba.txt"
    q.write_text("0.1 0.2 0.3 255 0 0 255\n0.4 0.5 0.6 0 255 0 255\n0.7 0.8 0.9 0 0 255 255\n")
    assert points_of(read_cloud(q)).shape == (3, 3)


def test_only_the_first_line_may_be_a_header(tmp_path):
    p = tmp_path / "c.xyz"
    p.write_text("1 2 x\n4 5 6\n")
    with pytest.raises(DataFormatError, match=r"c.xyz:1: expected three numbers"):
        read_cloud(p)
    p.write_text("x y z\nu v w\n4 5 6\n")
    with pytest.raises(DataFormatError, match=r"c.xyz:2: expected three numbers"):
        read_cloud(p)


def test_absurd_coordinates_are_a_format_error(tmp_path):
    p = tmp_path / "huge.xyz"
    p.write_text("1e200 0 0\n0 1 0\n0 0 1\n")
    with pytest.raises(DataFormatError, match=r"huge.xyz: points have a coordinate of magnitude"):
        read_cloud(p)
