import numpy as np
import pytest

from pointshape.camera import check_intrinsics
from pointshape.errors import InputError

K = [[535.0, 0.0, 319.5], [0, 535.0, 239.5], [0, 0, 1]]


def test_check_intrinsics_coerces_to_float64():
    out = check_intrinsics(K)
    assert out.dtype == np.float64 and out.shape == (3, 3)
    np.testing.assert_array_equal(out, K)


def test_check_intrinsics_rejects_bad_matrices():
    with pytest.raises(InputError, match=r"K_left of shape \(3, 3\), got shape \(2, 3\)"):
        check_intrinsics(np.zeros((2, 3)), "K_left")
    with pytest.raises(InputError, match="K contains NaN or inf"):
        check_intrinsics(np.full((3, 3), np.nan))
    with pytest.raises(InputError, match="not a camera matrix"):
        check_intrinsics(np.diag([535.0, -535.0, 1.0]))
    with pytest.raises(InputError, match=r"last row \[0, 0, 1\]"):
        check_intrinsics(np.diag([535.0, 535.0, 2.0]))
