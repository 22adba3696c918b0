"""Foreground of a range scan: the points in front of the first empty depth gap.

A stereo or depth scan of a table-top scene often also holds a far background (a wall,
the floor of the room) separated from the scene by a range of depths where the sensor
saw nothing. PCL's tutorial removes it with a fixed pass-through box in camera
coordinates (z in [0, 1.5] m), which refuses a scan whose camera looks along -z
(pyRANSAC-3D's ``caixa.ply``). :func:`foreground_mask` derives the cut from the data
instead: distances from the sensor are binned, and everything behind the first run of
empty bins at least ``gap`` long, behind at least half of the points, is background. A
scan without such a gap is kept whole.
"""

from __future__ import annotations

import numpy as np

from pointshape.cloud import check_points
from pointshape.errors import InputError

__all__ = ["foreground_mask"]


def foreground_mask(
    points: np.typing.ArrayLike,
    gap: float = 0.25,
    bin_size: float = 0.01,
    origin: np.typing.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Mask of the points in front of the first empty depth gap of at least ``gap``.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        Scan points in the sensor's frame (metres).
    gap : float
        Shortest run of depths without a point that separates scene and background (m).
    bin_size : float
        Width of the depth bins (m); a bin with no point is empty.
    origin : array-like, shape (3,)
        The sensor's position (the camera centre: the origin of its frame).

    Returns
    -------
    mask : ndarray of bool, shape (n_points,)
        True for the foreground; all True when there is no such gap.

    Examples
    --------
    >>> import numpy as np
    >>> near = np.c_[np.zeros((100, 2)), np.linspace(0.7, 1.0, 100)]
    >>> far = np.c_[np.zeros((40, 2)), np.linspace(2.0, 2.2, 40)]
    >>> int(foreground_mask(np.vstack([near, far])).sum())
    100
    """
    x = check_points(points, min_points=1, name="points")
    if not (np.isfinite(gap) and gap > 0 and np.isfinite(bin_size) and 0 < bin_size <= gap):
        raise InputError(
            f"Expected gap > 0 and 0 < bin_size <= gap (m), got gap={gap!r}, bin_size={bin_size!r}"
        )
    d = np.linalg.norm(x - np.asarray(origin, dtype=np.float64), axis=1)
    lo = float(d.min())
    idx = np.minimum(((d - lo) / bin_size).astype(np.int64), 10_000_000)
    counts = np.bincount(idx)
    cumulative = np.cumsum(counts)
    empty = np.r_[counts == 0, False]
    need = int(np.ceil(gap / bin_size))
    # runs of empty bins: starts and lengths
    edges = np.flatnonzero(np.diff(np.r_[False, empty].astype(np.int8)))
    starts, ends = edges[::2], edges[1::2]
    for s, e in zip(starts, ends, strict=True):
        if e - s >= need and cumulative[s - 1] >= 0.5 * len(x):
            return idx < s
    return np.ones(len(x), dtype=bool)
