"""Conversion between numpy arrays and Open3D tensor point clouds.

The currency between pipeline stages is ``open3d.t.geometry.PointCloud`` in
metres. Algorithms take and return numpy arrays; this module is the one place
where the two meet. Per-point attributes are stored as (n_points, k) tensors
(``station``, ``time``, ``orientation``, ``normals``, ``colors``, ``label``,
``sigma``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from pointshape.errors import InputError

#: Largest coordinate magnitude accepted (in any length unit): beyond it a file is corrupt or
#: its unit is wrong, and covariances would overflow.
MAX_COORDINATE = 1e9


class Mesh(NamedTuple):
    """A triangle mesh as the pipeline hands it on (world frame, metres).

    A named tuple, so ``vertices, triangles, colour = mesh`` works as with the bare tuples
    steps made before.

    Attributes
    ----------
    vertices : ndarray, shape (n_vertices, 3)
    triangles : ndarray of int, shape (n_triangles, 3)
    colour : (float, float, float)
        RGB in [0, 1].
    """

    vertices: np.ndarray
    triangles: np.ndarray
    colour: tuple[float, float, float]


def _o3d():
    import open3d as o3d  # imported lazily: Open3D costs ~0.5 s to import

    return o3d


#: A point set whose second principal extent is below this fraction of the first
#: (or below ``_MIN_SPREAD_M`` absolute) is treated as collinear.
_COLLINEAR_RTOL = 1e-6
#: Smallest RMS spread (metres) about the centroid a usable point set has.
_MIN_SPREAD_M = 1e-9


def check_points(
    points: np.typing.ArrayLike, min_points: int = 1, name: str = "points"
) -> np.ndarray:
    """Coerce to a finite float64 array of shape (n_points, 3), or raise :class:`InputError`."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"Expected {name} of shape (n_points, 3), got shape {arr.shape}")
    if arr.shape[0] < min_points:
        raise InputError(f"Expected at least {min_points} {name}, got {arr.shape[0]}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name} contain NaN or inf in {int(bad.sum())} rows (first: row {first})")
    if arr.size and np.abs(arr).max() > MAX_COORDINATE:
        row = int(np.flatnonzero((np.abs(arr) > MAX_COORDINATE).any(axis=1))[0])
        raise InputError(
            f"{name} have a coordinate of magnitude {np.abs(arr).max():.3g} (row {row}), beyond "
            f"{MAX_COORDINATE:.0e}: a corrupt file or a wrong unit"
        )
    return arr


def to_cloud(points: np.typing.ArrayLike, **attributes: np.typing.ArrayLike):
    """Build an ``open3d.t.geometry.PointCloud`` from points and per-point attributes.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        Positions in metres.
    **attributes : array-like, shape (n_points,) or (n_points, k)
        Per-point attributes; 1-D arrays become (n_points, 1).
    """
    o3d = _o3d()
    pts = check_points(points, min_points=0)
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(pts))
    for key, value in attributes.items():
        arr = np.asarray(value)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.shape[0] != pts.shape[0]:
            raise InputError(
                f"attribute {key!r} has {arr.shape[0]} rows, "
                f"expected {pts.shape[0]} (one per point)"
            )
        pcd.point[key] = o3d.core.Tensor(np.ascontiguousarray(arr))
    return pcd


def points_of(pcd) -> np.ndarray:
    """Positions of a tensor point cloud as a float64 array, shape (n_points, 3)."""
    return pcd.point.positions.numpy().astype(np.float64, copy=False)


def attributes_of(pcd) -> dict[str, np.ndarray]:
    """All per-point attributes except positions, as numpy arrays."""
    return {k: pcd.point[k].numpy() for k in pcd.point if k != "positions"}


def select(pcd, mask: np.typing.ArrayLike):
    """Return a new cloud with the points where ``mask`` is true (all attributes kept)."""
    mask = np.asarray(mask, dtype=bool)
    pts = points_of(pcd)
    attrs: Mapping[str, np.ndarray] = attributes_of(pcd)
    return to_cloud(pts[mask], **{k: v[mask] for k, v in attrs.items()})


def n_points(pcd) -> int:
    """Number of points of a tensor cloud."""
    return int(pcd.point.positions.shape[0]) if "positions" in pcd.point else 0


# --- point sets that fix a rotation (rigid transforms, calibration files) ----------------


def check_scatter(scatter: np.ndarray, n_used: int, name: str) -> None:
    """Raise :class:`InputError` if a weighted 3x3 scatter matrix is of coincident or
    collinear points (a rigid transform needs spread-out points)."""
    # RMS spread along the principal axes: square roots of the eigenvalues of the
    # weighted 3x3 scatter matrix (cheaper than an SVD of the n x 3 points)
    s = np.sqrt(np.clip(np.linalg.eigvalsh(scatter)[::-1], 0.0, None))
    if s[0] < _MIN_SPREAD_M:
        raise InputError(f"all {n_used} {name} coincide; a rigid transform needs spread-out points")
    if s[1] < max(_COLLINEAR_RTOL * s[0], _MIN_SPREAD_M):
        raise InputError(
            f"the {n_used} {name} are collinear (RMS spread along the principal axes "
            f"{s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}): the rotation about their line is "
            "undetermined; add points off the line"
        )


def count_weighted(w: np.ndarray, name: str) -> int:
    """Number of points with positive weight; :class:`InputError` if below 3."""
    n_used = int(np.count_nonzero(w > 0))
    if n_used < 3:
        raise InputError(
            f"Expected at least 3 {name} (with positive weight) to fix a rigid transform, "
            f"got {n_used}"
        )
    return n_used


def check_spread(
    points: np.ndarray, weights: np.ndarray | None = None, name: str = "points"
) -> None:
    """Raise :class:`InputError` if ``points`` cannot fix a rotation (few, coincident, collinear).

    Parameters
    ----------
    points : ndarray, shape (n_points, 3)
    weights : ndarray, shape (n_points,), optional
        Points with zero weight do not count.
    name : str
        How the points are called in the message.
    """
    points = np.asarray(points, dtype=np.float64)
    w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64)
    n_used = count_weighted(w, name)
    wn = w / w.sum()
    centred = points - wn @ points
    check_scatter(centred.T @ (centred * wn[:, None]), n_used, name)
