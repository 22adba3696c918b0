import numpy as np
import pytest

from pointshape.cloud import attributes_of, check_points, n_points, points_of, select, to_cloud
from pointshape.errors import InputError


def test_roundtrip_with_attributes():
    pts = np.arange(12, dtype=float).reshape(4, 3)
    pcd = to_cloud(pts, station=np.array([1, 2, 1, 2], dtype=np.int32), time=np.arange(4.0))
    assert n_points(pcd) == 4
    np.testing.assert_array_equal(points_of(pcd), pts)
    attrs = attributes_of(pcd)
    assert attrs["station"].shape == (4, 1)
    sub = select(pcd, [True, False, True, False])
    np.testing.assert_array_equal(points_of(sub), pts[[0, 2]])
    np.testing.assert_array_equal(attributes_of(sub)["time"][:, 0], [0.0, 2.0])


def test_check_points_errors_name_the_problem():
    with pytest.raises(InputError, match=r"shape \(n_points, 3\), got shape \(4, 2\)"):
        check_points(np.zeros((4, 2)))
    with pytest.raises(InputError, match="at least 5 points, got 4"):
        check_points(np.zeros((4, 3)), min_points=5)
    bad = np.zeros((4, 3))
    bad[2, 1] = np.nan
    with pytest.raises(InputError, match="NaN or inf in 1 rows \\(first: row 2\\)"):
        check_points(bad)


def test_attribute_length_mismatch():
    with pytest.raises(InputError, match="attribute 'time' has 3 rows, expected 4"):
        to_cloud(np.zeros((4, 3)), time=np.zeros(3))


def test_check_points_rejects_absurd_magnitudes():
    with pytest.raises(InputError, match=r"magnitude 1e\+12 \(row 1\).*wrong unit"):
        check_points([[0, 0, 0], [1e12, 0, 0]])
