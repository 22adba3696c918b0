"""Dense occupancy grids over a region of interest (ROI): log-odds per voxel.

The grid is dense over the ROI, so memory and time are bounded by the ROI, not by the
scene: 2 mm voxels over a 0.3 m cube are 3.4 million voxels, 17 MB (float32 log-odds
plus a bool "observed" flag). Voxels are aligned to multiples of the voxel size (as
OctoMap's keys are), so a map's voxel centres are OctoMap voxel centres at the same
resolution; voxel ``ijk`` has its centre at ``origin + (ijk + 0.5) * voxel_size``.

The update rule and defaults are OctoMap's (Hornung et al. 2013): log-odds
:math:`L = \\log(p / (1 - p))`, a hit adds :math:`L(0.7)`, a miss :math:`L(0.4)`, values
are clamped to :math:`[L(0.12), L(0.97)]` and a voxel is occupied above ``p = 0.5``.
Written by hand (numpy): OctoMap's octree has no dense, vectorised per-voxel weighted
update, and its bounding-box limit drops every ray that ends outside the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pointshape.errors import InputError
from pointshape.limits import LIMITS
from pointshape.limits import value as limit_value

__all__ = [
    "MAX_VOXELS",
    "GridSpec",
    "OccupancyMap",
    "OccupancyParams",
    "log_odds",
    "probability",
    "roi_from_points",
]

#: Largest number of voxels a grid may have unless told otherwise (``max_voxels``): the
#: ``voxels`` limit of :mod:`pointshape.limits` (30 million voxels are 150 MB of grid, a
#: 0.62 m cube at 2 mm; the variable ``POINTSHAPE_MAX_VOXELS`` raises it).
MAX_VOXELS = LIMITS["voxels"].default


def log_odds(p: float | np.ndarray) -> float | np.ndarray:
    """:math:`\\log(p / (1 - p))`."""
    p = np.asarray(p, dtype=np.float64)
    out = np.log(p / (1.0 - p))
    return float(out) if out.ndim == 0 else out


def probability(log_odds_value: float | np.ndarray) -> float | np.ndarray:
    """Inverse of :func:`log_odds`: :math:`1 / (1 + e^{-L})`."""
    L = np.asarray(log_odds_value, dtype=np.float64)
    out = 1.0 / (1.0 + np.exp(-L))
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class OccupancyParams:
    """OctoMap's update rule (probabilities; defaults are OctoMap's).

    Parameters
    ----------
    prob_hit, prob_miss : float
        Probability a hit / a miss stands for; one unit of evidence adds ``log_odds`` of it.
    clamp_min, clamp_max : float
        Clamping bounds of a voxel's probability.
    occupied : float
        A voxel is occupied above this probability.
    """

    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    occupied: float = 0.5

    def __post_init__(self) -> None:
        for name in ("prob_hit", "prob_miss", "clamp_min", "clamp_max", "occupied"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 < float(v) < 1.0):
                raise InputError(f"{name} must be a probability in (0, 1), got {v!r}")
        if not self.prob_hit > 0.5:
            raise InputError(f"prob_hit must be > 0.5 (evidence of occupied), got {self.prob_hit}")
        if not self.prob_miss < 0.5:
            raise InputError(f"prob_miss must be < 0.5 (evidence of free), got {self.prob_miss}")
        if not self.clamp_min < self.occupied < self.clamp_max:
            raise InputError(
                f"expected clamp_min < occupied < clamp_max, got {self.clamp_min}, "
                f"{self.occupied}, {self.clamp_max}"
            )

    @property
    def log_hit(self) -> float:
        return float(log_odds(self.prob_hit))

    @property
    def log_miss(self) -> float:
        return float(log_odds(self.prob_miss))

    @property
    def log_min(self) -> float:
        return float(log_odds(self.clamp_min))

    @property
    def log_max(self) -> float:
        return float(log_odds(self.clamp_max))

    @property
    def log_occupied(self) -> float:
        return float(log_odds(self.occupied))


@dataclass(frozen=True)
class GridSpec:
    """Where a grid lies: ``origin`` (its low corner), ``voxel_size`` and ``shape``.

    Make one with :meth:`from_roi`; two maps can be fused only on equal specs.
    """

    origin: tuple[float, float, float]
    voxel_size: float
    shape: tuple[int, int, int]

    @classmethod
    def from_roi(
        cls,
        roi_min: np.typing.ArrayLike,
        roi_max: np.typing.ArrayLike,
        voxel_size: float = 0.002,
        max_voxels: int | None = None,
    ) -> GridSpec:
        """The grid of voxels (aligned to multiples of ``voxel_size``) that covers a box.

        Raises
        ------
        InputError
            ``voxel_size <= 0``, a box that is not finite or is empty, or a grid of more
            than ``max_voxels`` voxels (the message gives the count and how to raise it).
            ``None`` takes the ``voxels`` limit of :mod:`pointshape.limits` (its environment
            variable ``POINTSHAPE_MAX_VOXELS`` if set); 0 turns the limit off.
        """
        if max_voxels is None:
            max_voxels = limit_value("voxels")
        v = float(voxel_size)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"voxel_size must be a positive number of metres, got {voxel_size}")
        lo = np.asarray(roi_min, dtype=np.float64).reshape(-1)
        hi = np.asarray(roi_max, dtype=np.float64).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,):
            raise InputError(
                f"roi_min and roi_max need 3 numbers, got {lo.tolist()}, {hi.tolist()}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise InputError(f"the ROI is not finite: {lo.tolist()} .. {hi.tolist()}")
        if not np.all(hi > lo):
            raise InputError(
                f"the ROI is empty: roi_max {hi.tolist()} must exceed roi_min {lo.tolist()} "
                "on every axis"
            )
        origin = np.floor(lo / v) * v
        shape = np.maximum(np.ceil((hi - origin) / v - 1e-9), 1).astype(np.int64)
        n = int(np.prod(shape.astype(object)))
        if max_voxels and n > int(max_voxels):
            size = (hi - lo).round(4).tolist()
            raise InputError(
                f"the ROI {size} m at voxel_size {v} m needs {n:,} voxels "
                f"({shape[0]} x {shape[1]} x {shape[2]}), more than the limit "
                f"max_voxels = {int(max_voxels):,}; raise max_voxels (or the variable "
                "POINTSHAPE_MAX_VOXELS), use a larger "
                "voxel_size or a smaller ROI"
            )
        return cls(tuple(float(x) for x in origin), v, tuple(int(s) for s in shape))

    @property
    def n_voxels(self) -> int:
        return int(np.prod(self.shape))

    @property
    def roi_min(self) -> np.ndarray:
        return np.asarray(self.origin)

    @property
    def roi_max(self) -> np.ndarray:
        return np.asarray(self.origin) + np.asarray(self.shape) * self.voxel_size

    def flat_keys(self, points: np.ndarray) -> np.ndarray:
        """Flat voxel index of each point (C order), -1 outside the grid."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ijk = np.floor((p - np.asarray(self.origin)) / self.voxel_size)
        shape = np.asarray(self.shape)
        inside = np.all((ijk >= 0) & (ijk < shape), axis=1)
        ijk = np.where(inside[:, None], ijk, 0).astype(np.int64)
        keys = (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]
        keys[~inside] = -1
        return keys

    def centres(self, ijk: np.ndarray) -> np.ndarray:
        """Voxel centres, ``origin + (ijk + 0.5) * voxel_size``."""
        return np.asarray(self.origin) + (np.asarray(ijk, dtype=np.float64) + 0.5) * self.voxel_size


@dataclass(eq=False)
class OccupancyMap:
    """A dense occupancy map: log-odds and an "observed" flag per voxel.

    Unobserved voxels hold the prior (log-odds 0, ``p = 0.5``) and count neither as free
    nor as occupied.

    Parameters
    ----------
    spec : GridSpec
    params : OccupancyParams
    """

    spec: GridSpec
    params: OccupancyParams = field(default_factory=OccupancyParams)
    log_odds: np.ndarray = field(init=False, repr=False)
    observed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.log_odds = np.zeros(self.spec.shape, dtype=np.float32)
        self.observed = np.zeros(self.spec.shape, dtype=bool)

    # --- updates --------------------------------------------------------------------------

    def integrate(self, keys: np.ndarray, updates: np.ndarray) -> OccupancyMap:
        """Add one scan's log-odds ``updates`` at flat voxel ``keys`` and clamp.

        Updates of the same key are summed first (one update per voxel per scan, as
        OctoMap's ``computeUpdate`` does), then the voxel is clamped, as OctoMap clamps
        after each update.
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        upd = np.asarray(updates, dtype=np.float64).reshape(-1)
        if keys.shape != upd.shape:
            raise InputError(f"keys {keys.shape} and updates {upd.shape} differ in length")
        if keys.size == 0:
            return self
        if keys.min() < 0 or keys.max() >= self.spec.n_voxels:
            raise InputError("voxel keys outside the grid")
        uniq, inv = np.unique(keys, return_inverse=True)
        total = np.bincount(inv, weights=upd)
        flat_L = self.log_odds.reshape(-1)
        p = self.params
        flat_L[uniq] = np.clip(flat_L[uniq] + total, p.log_min, p.log_max)
        self.observed.reshape(-1)[uniq] = True
        return self

    # --- queries --------------------------------------------------------------------------

    @property
    def probability(self) -> np.ndarray:
        """Occupancy probability per voxel (0.5 where unobserved)."""
        return probability(self.log_odds)

    @property
    def occupied(self) -> np.ndarray:
        """Observed voxels above the occupancy threshold, bool, grid shape."""
        return self.observed & (self.log_odds > self.params.log_occupied)

    @property
    def n_observed(self) -> int:
        return int(self.observed.sum())

    @property
    def n_occupied(self) -> int:
        return int(self.occupied.sum())

    def probability_at(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Occupancy probability at world points (0.5, the prior, outside the grid or where
        unobserved)."""
        keys = self.spec.flat_keys(np.asarray(points, dtype=np.float64))
        out = np.full(keys.shape, 0.5)
        ok = keys >= 0
        flat_obs = self.observed.reshape(-1)
        flat_L = self.log_odds.reshape(-1)
        sel = np.flatnonzero(ok)[flat_obs[keys[ok]]]
        out[sel] = probability(flat_L[keys[sel]].astype(np.float64))
        return out

    def sparse(self) -> tuple[np.ndarray, np.ndarray]:
        """``ijk`` (n, 3) int32 and ``log_odds`` (n,) float32 of every observed voxel."""
        ijk = np.argwhere(self.observed).astype(np.int32)
        return ijk, self.log_odds[self.observed].astype(np.float32)

    def copy(self) -> OccupancyMap:
        out = OccupancyMap(self.spec, self.params)
        out.log_odds[...] = self.log_odds
        out.observed[...] = self.observed
        return out

    @classmethod
    def from_sparse(
        cls,
        spec: GridSpec,
        ijk: np.ndarray,
        values: np.ndarray,
        params: OccupancyParams | None = None,
    ) -> OccupancyMap:
        """A map from observed voxels (``ijk``, log-odds), e.g. read from an ``.npz``."""
        m = cls(spec, params or OccupancyParams())
        ijk = np.asarray(ijk, dtype=np.int64).reshape(-1, 3)
        values = np.asarray(values, dtype=np.float32).reshape(-1)
        if len(ijk) != len(values):
            raise InputError(f"{len(ijk)} voxel indices but {len(values)} log-odds values")
        if len(ijk) and (ijk.min() < 0 or np.any(ijk.max(axis=0) >= np.asarray(spec.shape))):
            raise InputError(f"voxel indices outside the grid of shape {spec.shape}")
        m.log_odds[tuple(ijk.T)] = values
        m.observed[tuple(ijk.T)] = True
        return m


def roi_from_points(
    points: np.typing.ArrayLike, margin_m: float = 0.03
) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of ``points`` grown by ``margin_m`` on every side."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        raise InputError("no finite point to make an ROI from (give roi_min and roi_max)")
    if not (math.isfinite(margin_m) and margin_m >= 0):
        raise InputError(f"the ROI margin must be >= 0 m, got {margin_m}")
    return p.min(axis=0) - margin_m, p.max(axis=0) + margin_m
