"""Matplotlib figures of occupancy maps (PNG): maps side by side and a probability slice."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pointshape.errors import InputError
from pointshape.fusion._grid import OccupancyMap

__all__ = ["plot_maps", "plot_slice", "shaded_vertex_colors"]

_AXES = {"x": 0, "y": 1, "z": 2}


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    import io

    from pointshape.io.outdir import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return atomic_write_bytes(path, buf.getvalue())


def _extent(m: OccupancyMap, h: int, v: int) -> list[float]:
    lo, hi = m.spec.roi_min, m.spec.roi_max
    return [lo[h] * 1e3, hi[h] * 1e3, lo[v] * 1e3, hi[v] * 1e3]


def plot_maps(path: str | Path, maps: Mapping[str, OccupancyMap], axis: str = "y") -> Path:
    """Each map seen along ``axis``: the largest observed probability of each column
    (white: never observed), side by side with a shared colour scale."""
    plt = _figure()
    if not maps:
        raise InputError("plot_maps needs at least one map")
    a = _AXES[axis]
    h, v = [i for i in range(3) if i != a]
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 6.0), squeeze=False)
    im = None
    for ax, (name, m) in zip(axes[0], maps.items(), strict=True):
        P = np.where(m.observed, m.probability, -np.inf).max(axis=a)
        P = np.ma.masked_invalid(np.where(np.isfinite(P), P, np.nan))
        im = ax.imshow(P.T, origin="lower", extent=_extent(m, h, v), vmin=0, vmax=1, cmap="viridis")
        ax.set_title(f"{name}\n{m.n_occupied:,} occupied / {m.n_observed:,} observed", fontsize=9)
        ax.set_xlabel(f"{'xyz'[h]} (mm)")
        ax.set_ylabel(f"{'xyz'[v]} (mm)")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label=f"max P(occupied) along {axis}")
    try:
        return _save(fig, Path(path))
    finally:
        plt.close(fig)


def plot_slice(
    path: str | Path, m: OccupancyMap, axis: str = "x", at_m: float | None = None
) -> Path:
    """One slice of the map across ``axis`` at ``at_m`` (default the middle), coloured by
    probability; grey where never observed."""
    plt = _figure()
    a = _AXES[axis]
    lo, hi = m.spec.roi_min, m.spec.roi_max
    at = (lo[a] + hi[a]) / 2 if at_m is None else float(at_m)
    if not lo[a] <= at < hi[a]:
        raise InputError(f"slice at {axis} = {at} m is outside the ROI {lo[a]} .. {hi[a]} m")
    i = int((at - lo[a]) / m.spec.voxel_size)
    P = np.take(m.probability, i, axis=a)
    obs = np.take(m.observed, i, axis=a)
    h, v = [k for k in range(3) if k != a]
    fig, ax = plt.subplots(figsize=(5.5, 7.0))
    ax.set_facecolor("0.75")
    im = ax.imshow(
        np.ma.masked_array(P, ~obs).T,
        origin="lower",
        extent=_extent(m, h, v),
        vmin=0,
        vmax=1,
        cmap="RdBu_r",
    )
    ax.set_title(f"P(occupied), slice {axis} = {at * 1e3:.1f} mm (grey: unobserved)", fontsize=9)
    ax.set_xlabel(f"{'xyz'[h]} (mm)")
    ax.set_ylabel(f"{'xyz'[v]} (mm)")
    fig.colorbar(im, ax=ax, shrink=0.8)
    try:
        return _save(fig, Path(path))
    finally:
        plt.close(fig)


def shaded_vertex_colors(
    vertices: np.ndarray,
    triangles: np.ndarray,
    rgb: tuple[float, float, float],
    light: tuple[float, float, float] = (0.3, -1.0, 0.8),
) -> np.ndarray:
    """Per-vertex colours of a mesh shaded by a fixed light (two-sided Lambert, with an
    ambient floor), for drawing it unlit: ``rgb * (0.35 + 0.65 |n . l|)``."""
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    n = np.zeros_like(V)
    if len(F):
        fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        for i in range(3):
            np.add.at(n, F[:, i], fn)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    lit = np.asarray(light, dtype=np.float64)
    lit /= np.linalg.norm(lit)
    shade = 0.35 + 0.65 * np.abs(n @ lit)
    return np.clip(shade[:, None] * np.asarray(rgb, dtype=np.float64)[None, :], 0.0, 1.0)
