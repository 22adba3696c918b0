"""Pinhole camera helpers shared by calibration and rendering (OpenCV conventions)."""

from __future__ import annotations

import numpy as np

from pointshape.errors import InputError


def check_intrinsics(K: np.typing.ArrayLike, name: str = "K") -> np.ndarray:
    """Coerce to a float64 camera matrix, shape (3, 3) (fx, fy > 0, last row 0 0 1), or raise."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise InputError(f"Expected {name} of shape (3, 3), got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise InputError(f"{name} contains NaN or inf")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0.0, 0.0, 1.0]):
        raise InputError(
            f"{name} is not a camera matrix (fx, fy > 0, last row [0, 0, 1]), got {K.tolist()}"
        )
    return K
