"""Bayesian fusion of per-sensor maps and surface extraction.

Fusion assumes the sensors' errors are independent given the true occupancy, so their
evidence multiplies: in log-odds the per-sensor values add, and the prior, counted once
per map, is taken off ``n - 1`` times (the prior is ``p = 0.5``, log-odds 0, here):

.. math:: L_{fused} = \\mathrm{clamp}\\Big(\\sum_s L_s - (n - 1) L_0\\Big)

The surface is the ``p = 0.5`` level set of the fused log-odds, smoothed first by
normalized convolution (Knutsson and Westin 1993): ``G * (c L) / G * c`` with ``c`` the
observed mask and ``G`` a Gaussian of about one voxel, which also gives a certainty
``G * c`` that extends the observed region across gaps of a voxel or two (between tactile
traces). Marching cubes (scikit-image) runs only over cubes whose eight corners are
certain, so no wall is made against the unobserved inside of an object.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pointshape.errors import InputError
from pointshape.fusion._grid import OccupancyMap

__all__ = ["extract_surface", "fuse", "smooth_log_odds"]


def fuse(maps: Sequence[OccupancyMap]) -> OccupancyMap:
    """Fuse per-sensor maps on one grid into a global map (see the module notes).

    Raises
    ------
    InputError
        No map, or maps on different grids or with different update rules.
    """
    maps = list(maps)
    if not maps:
        raise InputError("fuse needs at least one map")
    first = maps[0]
    for i, m in enumerate(maps[1:], start=1):
        if m.spec != first.spec:
            raise InputError(
                f"maps are on different grids: map 0 has origin {list(first.spec.origin)}, "
                f"voxel {first.spec.voxel_size} m, shape {list(first.spec.shape)}; map {i} "
                f"has origin {list(m.spec.origin)}, voxel {m.spec.voxel_size} m, shape "
                f"{list(m.spec.shape)}"
            )
        if m.params != first.params:
            raise InputError(
                f"maps use different update rules: map 0 {first.params}, map {i} {m.params}"
            )
    out = OccupancyMap(first.spec, first.params)
    total = np.zeros(first.spec.shape, dtype=np.float64)
    for m in maps:
        total += np.where(m.observed, m.log_odds, 0.0)  # unobserved: the prior, 0
        out.observed |= m.observed
    p = first.params
    out.log_odds[...] = np.where(out.observed, np.clip(total, p.log_min, p.log_max), 0.0)
    return out


def smooth_log_odds(m: OccupancyMap, sigma_voxels: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Normalized convolution of the observed log-odds: ``(smoothed, certainty)``.

    ``sigma_voxels = 0`` returns the map's own values and its observed mask as certainty.
    """
    from scipy.ndimage import gaussian_filter

    if not (np.isfinite(sigma_voxels) and sigma_voxels >= 0):
        raise InputError(f"sigma_voxels must be >= 0, got {sigma_voxels}")
    c = m.observed.astype(np.float32)
    L = np.where(m.observed, m.log_odds, 0.0).astype(np.float32)
    if sigma_voxels == 0:
        return L, c
    num = gaussian_filter(L * c, sigma_voxels, mode="constant", truncate=3.0)
    den = gaussian_filter(c, sigma_voxels, mode="constant", truncate=3.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 1e-6, num / den, 0.0).astype(np.float32)
    return out, den


def extract_surface(
    m: OccupancyMap,
    sigma_voxels: float = 1.0,
    min_certainty: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of the occupied region's boundary, world frame, metres.

    Parameters
    ----------
    m : OccupancyMap
    sigma_voxels : float
        Normalized-convolution smoothing (Gaussian sigma in voxels), 0 = off.
    min_certainty : float
        Cubes are meshed only where all eight corners have a certainty (the smoothed
        observed mask) of at least this.

    Returns
    -------
    vertices : ndarray, shape (n, 3)
    triangles : ndarray of int64, shape (m, 3)
        Counter-clockwise seen from the free side (normals point out of the object).
    """
    from skimage.measure import marching_cubes

    if not 0 < min_certainty <= 1:
        raise InputError(f"min_certainty must be in (0, 1], got {min_certainty}")
    L, cert = smooth_log_odds(m, sigma_voxels)
    ok = cert >= min_certainty - 1e-6
    level = m.params.log_occupied
    cube = np.zeros_like(ok)
    cube[:-1, :-1, :-1] = (
        ok[:-1, :-1, :-1]
        & ok[1:, :-1, :-1]
        & ok[:-1, 1:, :-1]
        & ok[:-1, :-1, 1:]
        & ok[1:, 1:, :-1]
        & ok[1:, :-1, 1:]
        & ok[:-1, 1:, 1:]
        & ok[1:, 1:, 1:]
    )
    empty = (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    if min(m.spec.shape) < 2 or not cube.any():
        return empty
    vals = L[cube]
    if not (vals.min() < level < vals.max()):
        return empty
    try:
        verts, faces, _, _ = marching_cubes(L, level=level, mask=cube)
    except (ValueError, RuntimeError):
        return empty
    # scikit-image orients faces toward increasing values (into the object): flip them
    faces = faces[:, ::-1].astype(np.int64)
    verts = np.asarray(m.spec.origin) + (verts + 0.5) * m.spec.voxel_size
    return verts, faces
