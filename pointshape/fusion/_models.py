"""Inverse sensor models: a sensor's bundle -> per-voxel evidence -> log-odds updates.

Both models turn their bundle into two per-voxel amounts for one scan:

- ``free``: how often the voxel was seen empty, in crossings (a ray or a finger segment
  through a voxel adds its length inside it divided by the mean chord of a cube, 2/3 of
  its edge, so a ray counts about once per voxel it crosses);
- ``hit``: how many surface points lie in the voxel, each point's position spread by its
  own uncertainty (a stereo endpoint along its ray by ``sigma_depth``; a contact along
  its normal by the tracker error and across it by ``spread_m``), so each point adds a
  total of 1 over the voxels it may be in.

The log-odds update of a voxel is ``hit * L(p_hit) + free * L(p_miss)``: every ray and
every finger pass counts (calibrated free space, as one update per ray), and a hit is
not dropped in one end voxel but spread, so a ray that ends a noise's width too deep does
not carve the surface voxel it passes (it leaves part of its hit there). In
``hit_beats_miss`` mode (OctoMap's rule, per voxel per scan) a voxel whose hit evidence
reaches ``hit_min`` takes no free update from that scan.

Written by hand (vectorised numpy): the rays are clipped to the grid's box (slab test),
sampled at sub-voxel steps, and the samples' weights summed per flat voxel key with
``np.bincount``; no library does weighted, uncertainty-spread ray insertion into a
dense ROI (OctoMap inserts unweighted end points and carves whole voxels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from pointshape.errors import InputError
from pointshape.fusion._grid import GridSpec, OccupancyMap, OccupancyParams
from pointshape.sources.stereo import RayBundle
from pointshape.sources.tactile import ContactSet, SweptVolume

__all__ = ["StereoModel", "TouchModel", "stereo_map", "touch_map"]

#: Samples per chunk (bounds the memory of the ray sampling, ~100 bytes per sample).
_CHUNK_SAMPLES = 2_000_000
_SQRT_2PI = math.sqrt(2.0 * math.pi)
#: Mean chord of a cube crossed by random lines, in edges (Cauchy: 4 V / S = 2/3): a ray's
#: free path through a voxel divided by it counts about once per voxel it crosses, as
#: OctoMap's one update per ray.
_MEAN_CHORD = 2.0 / 3.0


def _clip(o: np.ndarray, u: np.ndarray, t0, t1, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Slab test: the part [a, b] of each ray o + t u, t in [t0, t1], inside the box."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / u
        ta = (lo - o) * inv
        tb = (hi - o) * inv
    # a zero direction component: inside the slab means any t, outside means none
    par = u == 0
    inside = (o >= lo) & (o <= hi)
    ta = np.where(par, np.where(inside, -np.inf, np.inf), ta)
    tb = np.where(par, np.where(inside, np.inf, -np.inf), tb)
    a = np.maximum(np.minimum(ta, tb).max(axis=1), t0)
    b = np.minimum(np.maximum(ta, tb).min(axis=1), t1)
    return a, b


class _Rays:
    """Rays ``o + t u`` in grid units (voxel lengths from the grid's origin), float32."""

    def __init__(self, spec: GridSpec, o: np.ndarray, u: np.ndarray):
        v = spec.voxel_size
        g = (np.asarray(o, dtype=np.float64) - np.asarray(spec.origin)) / v
        self.g = [np.ascontiguousarray(g[:, i], dtype=np.float32) for i in range(3)]
        self.u = [np.ascontiguousarray(u[:, i] / v, dtype=np.float32) for i in range(3)]
        self.shape = spec.shape

    def keys(self, idx: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Flat voxel keys of the points at ``t`` (metres) on rays ``idx``."""
        out = None
        wide = np.int64 if int(np.prod(self.shape)) >= 2**31 else np.int32
        for axis in range(3):
            c = self.u[axis][idx] * t
            c += self.g[axis][idx]
            np.floor(c, out=c)
            np.clip(c, 0, self.shape[axis] - 1, out=c)
            i = c.astype(wide)
            out = i if out is None else out * self.shape[axis] + i
        return out


def _samples(a: np.ndarray, b: np.ndarray, step: float, chunk: int = _CHUNK_SAMPLES):
    """Sample the segments [a, b] of rays at about ``step`` (metres).

    Yields chunks ``(ray index, t, sample length)``, float32, of at most
    ``chunk`` samples; each sample stands for the length ``dl`` around it.
    """
    length = np.where(b > a, b - a, 0.0)
    n = np.where(length > 0, np.maximum(np.rint(length / step), 1), 0).astype(np.int64)
    rays = np.flatnonzero(n)
    if rays.size == 0:
        return
    csum = np.cumsum(n[rays])
    a32 = a.astype(np.float32)
    dl_ray = (length / np.maximum(n, 1)).astype(np.float32)
    start = 0
    while start < rays.size:
        base = csum[start - 1] if start else 0
        stop = max(int(np.searchsorted(csum, base + chunk, side="right")), start + 1)
        r = rays[start:stop]
        counts = n[r]
        idx = np.repeat(r.astype(np.int32), counts)
        k = np.arange(idx.size, dtype=np.float32)
        k -= np.repeat((np.cumsum(counts) - counts).astype(np.float32), counts)
        dl = dl_ray[idx]
        t = a32[idx] + (k + np.float32(0.5)) * dl
        yield idx, t, dl
        start = stop


def _add(out: np.ndarray, keys: np.ndarray, weights: np.ndarray) -> None:
    out += np.bincount(keys, weights=weights, minlength=out.size)


def _to_updates(free, hit, params: OccupancyParams, hit_beats_miss, hit_min, min_evidence):
    observed = (free + hit) >= min_evidence
    f = free
    if hit_beats_miss:
        f = np.where(hit >= hit_min, 0.0, free)
    keys = np.flatnonzero(observed)
    upd = hit[keys] * params.log_hit + f[keys] * params.log_miss
    return keys, upd


@dataclass(frozen=True)
class StereoModel:
    """Inverse sensor model of stereo rays.

    Parameters
    ----------
    n_sigma : float
        A hit is spread over ``endpoint +- n_sigma * sigma_depth`` along its ray (Gaussian).
    step_fraction : float
        Sampling step along the rays near their end points, as a fraction of the voxel.
    free_step_fraction : float
        Sampling step of the free part before that (each sample counts for its length,
        so a step of a voxel keeps the expected evidence of every voxel; it halves the
        samples of the background rays that cross the ROI).
    free_margin_sigma : float
        Free evidence fades as ``1 - Phi((t - r + m sigma) / sigma)`` near the endpoint
        at range ``r`` (``m`` this margin): 0 gives the exact Gaussian complement.
    hit_beats_miss : bool
        OctoMap's rule: a voxel with hit evidence >= ``hit_min`` in this scan gets no
        free update from it.
    hit_min : float
        See ``hit_beats_miss``.
    min_evidence : float
        A voxel is observed when its free plus hit evidence reaches this.
    centre_shift : float
        The evidence is laid out as if each point were this many voxels deeper: a hit
        fills its voxel, and marching cubes between voxel centres puts the surface in
        front of the point otherwise (a plane at known depth, 2 mm voxels: 0 gives
        -1.0 mm, 0.5 gives -0.1 to +0.2 mm).
    behind_m, behind_weight : float
        Occupied evidence on the ray beyond the endpoint, to ``behind_m`` past it,
        ``behind_weight`` per voxel length (the object goes on behind its surface):
        weaker than a hit, so that free evidence from elsewhere wins on thin parts.
    """

    n_sigma: float = 3.0
    step_fraction: float = 0.5
    free_step_fraction: float = 1.0
    free_margin_sigma: float = 0.0
    hit_beats_miss: bool = False
    hit_min: float = 0.5
    min_evidence: float = 0.1
    behind_m: float = 0.02
    behind_weight: float = 0.5
    centre_shift: float = 0.5

    def __post_init__(self) -> None:
        if not (self.behind_m >= 0 and self.behind_weight >= 0):
            raise InputError(
                f"behind_m and behind_weight must be >= 0, got {self.behind_m}, "
                f"{self.behind_weight}"
            )
        if not (0 < self.free_step_fraction <= 2):
            raise InputError(f"free_step_fraction must be in (0, 2], got {self.free_step_fraction}")
        if not (self.n_sigma > 0 and 0 < self.step_fraction <= 1 and self.min_evidence > 0):
            raise InputError(
                "n_sigma and min_evidence must be > 0, step_fraction in (0, 1], got "
                f"{self.n_sigma}, {self.min_evidence}, {self.step_fraction}"
            )

    def evidence(self, rays: RayBundle, spec: GridSpec) -> tuple[np.ndarray, np.ndarray]:
        """Per-voxel ``free`` and ``hit`` evidence (flat float64 arrays over the grid)."""
        free = np.zeros(spec.n_voxels)
        hit = np.zeros(spec.n_voxels)
        if len(rays) == 0:
            return free, hit
        o, e, s = rays.origins, rays.endpoints, rays.sigma_depth
        vec = e - o
        r = np.linalg.norm(vec, axis=1)
        keep = r > 0
        o, s, r, u = o[keep], s[keep], r[keep], vec[keep] / r[keep, None]
        lo, hi = spec.roi_min, spec.roi_max
        v = spec.voxel_size
        # voxel values stand for their centres, between which marching cubes interpolates;
        # a hit fills its whole voxel, whose centre lies on average half a voxel behind
        # the point: the evidence is laid out centre_shift voxels deeper (docs/fusion.md)
        r = r + self.centre_shift * v
        step = self.step_fraction * v
        chord = _MEAN_CHORD * v
        band = self.n_sigma * s
        margin = self.free_margin_sigma * s
        # one slab test per ray; rays that miss the box cost nothing more
        a_box, b_box = _clip(o, u, 0.0, np.inf, lo, hi)
        cross = b_box > a_box
        o, u, r, s = o[cross], u[cross], r[cross], s[cross]
        a_box, b_box, band, margin = a_box[cross], b_box[cross], band[cross], margin[cross]
        grid = _Rays(spec, o, u)
        t_band = np.maximum(r - band - margin, 0.0)
        # free part, before the hit band: weight = crossings
        a, b = a_box, np.minimum(b_box, t_band)
        for idx, t, dl in _samples(a, b, self.free_step_fraction * v):
            _add(free, grid.keys(idx, t), dl / chord)
        # the band around the endpoint: hit density, the fading free evidence and the
        # occupied evidence behind the point
        behind = self.behind_m if self.behind_weight > 0 else 0.0
        a, b = np.maximum(a_box, t_band), np.minimum(b_box, r + np.maximum(band, behind))
        r32, s32 = r.astype(np.float32), s.astype(np.float32)
        for idx, t, dl in _samples(a, b, step):
            keys = grid.keys(idx, t)
            z = (t - r32[idx]) / s32[idx]
            _add(free, keys, dl / chord * ndtr(-(z + self.free_margin_sigma)))
            w = np.where(np.abs(z) <= self.n_sigma, np.exp(-0.5 * z * z) / _SQRT_2PI / s32[idx], 0)
            if behind > 0:
                past = t - r32[idx]
                w = w + ((past >= 0) & (past <= behind)) * np.float32(self.behind_weight / v)
            _add(hit, keys, w * dl)
        return free, hit

    def updates(
        self, rays: RayBundle, spec: GridSpec, params: OccupancyParams
    ) -> tuple[np.ndarray, np.ndarray]:
        """Flat voxel keys and log-odds updates of one scan."""
        free, hit = self.evidence(rays, spec)
        return _to_updates(free, hit, params, self.hit_beats_miss, self.hit_min, self.min_evidence)


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


@dataclass(frozen=True)
class TouchModel:
    """Inverse sensor model of touch.

    Parameters
    ----------
    n_sigma : float
        A contact's hit is spread along its normal over ``+- n_sigma * sigma`` (Gaussian).
    spread_m : float
        Spread of a hit across the normal (the finger pad's contact patch): the hit is
        shared by the contact point (0.4) and six points on a circle of this radius
        (0.1 each).
    ball_m : float
        Radius of the ball, tangent to the surface at the contact from the inside, that
        is evidence of occupied (inside any object whose curvature radius is larger).
    behind_m, behind_weight : float
        That ball is swept along the inward normal to ``behind_m`` deep (a finger cannot
        press into free space), ``behind_weight`` per voxel length of its axis.
    step_fraction, min_evidence : float
        As in :class:`StereoModel`.
    """

    n_sigma: float = 3.0
    spread_m: float = 0.0015
    ball_m: float = 0.004
    behind_m: float = 0.01
    step_fraction: float = 0.5
    min_evidence: float = 0.1
    behind_weight: float = 0.5

    def __post_init__(self) -> None:
        if not (self.n_sigma > 0 and min(self.spread_m, self.ball_m, self.behind_m) >= 0):
            raise InputError(
                "n_sigma must be > 0, spread_m, ball_m and behind_m >= 0, got "
                f"{self.n_sigma}, {self.spread_m}, {self.ball_m}, {self.behind_m}"
            )
        if self.behind_weight < 0:
            raise InputError(f"behind_weight must be >= 0, got {self.behind_weight}")
        if not (0 < self.step_fraction <= 1 and self.min_evidence > 0):
            raise InputError("step_fraction must be in (0, 1] and min_evidence > 0")

    def evidence(
        self, contacts: ContactSet, swept: SweptVolume, spec: GridSpec
    ) -> tuple[np.ndarray, np.ndarray]:
        free = np.zeros(spec.n_voxels)
        hit = np.zeros(spec.n_voxels)
        v = spec.voxel_size
        step = self.step_fraction * v
        for rho in np.unique(swept.radius):
            sel = swept.radius == rho
            self._swept(swept.starts[sel], swept.ends[sel], float(rho), spec, free, 1 / _MEAN_CHORD)
        if len(contacts):
            p, n, s = contacts.points, contacts.normals, contacts.sigma
            m = 2 * int(math.ceil(self.n_sigma * float(s.max()) / step)) + 1
            z = np.linspace(-self.n_sigma, self.n_sigma, m)
            w_n = np.exp(-0.5 * z * z)
            w_n /= w_n.sum()
            t1, t2 = _tangents(n)
            ang = np.arange(6) * (np.pi / 3.0)
            r_s = self.spread_m
            ring = [(0.0, 0.0, 0.4)]
            if r_s > 0:
                ring += [(r_s * math.cos(q), r_s * math.sin(q), 0.1) for q in ang]
            scale = 1.0 / sum(w for *_, w in ring)
            for x, y, w in ring:
                centre = p + x * t1 + y * t2
                pts = centre[:, None, :] + (z[None, :] * s[:, None])[..., None] * n[:, None, :]
                keys = spec.flat_keys(pts.reshape(-1, 3))
                ww = np.broadcast_to(w * scale * w_n, (len(p), m)).reshape(-1)
                _add(hit, keys[keys >= 0], ww[keys >= 0])
            if self.behind_m > 0 and self.behind_weight > 0:
                # a ball of radius ball_m tangent to the surface at the contact, from the
                # inside, swept to behind_m deep: inside any object whose curvature radius
                # is at least ball_m
                rho = min(self.ball_m, self.behind_m / 2)
                p0, p1 = p + n * rho, p + n * (self.behind_m - rho)
                self._swept(p0, p1, rho, spec, hit, self.behind_weight)
        return free, hit

    def _swept(self, p0, p1, rho, spec: GridSpec, out: np.ndarray, weight: float = 1.0) -> None:
        """Evidence of capsules into ``out``: ``weight`` per voxel length of the axis, spread
        over a ball of radius ``rho`` sampled on a lattice of 2/3 voxel spacing."""
        v = spec.voxel_size
        step = self.step_fraction * v
        vec = p1 - p0
        length = np.linalg.norm(vec, axis=1)
        # a point (zero length) is sampled once: give it a tiny direction and length
        u = np.where(length[:, None] > 0, vec / np.maximum(length, 1e-300)[:, None], 0.0)
        u[length == 0, 0] = 1.0
        length = np.maximum(length, step * 1e-3)
        # the ball's lattice: 2/3 of the voxel's spacing (coarser misses voxels at its rim)
        h = v * 2.0 / 3.0
        k = np.arange(-int(rho / h), int(rho / h) + 1) * h
        ball = np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)
        ball = ball[np.linalg.norm(ball, axis=1) <= rho + 1e-12] if rho > 0 else np.zeros((1, 3))
        share = (h / v) ** 2 if rho > 0 else 1.0
        lo, hi = spec.roi_min - rho, spec.roi_max + rho
        a, b = _clip(p0, u, 0.0, length, lo, hi)
        chunk = max(_CHUNK_SAMPLES // len(ball), 1)
        for idx, t, dl in _samples(a, b, step, chunk):
            centre = p0[idx] + u[idx] * t[:, None]
            pts = (centre[:, None, :] + ball[None, :, :]).reshape(-1, 3)
            keys = spec.flat_keys(pts)
            w = np.repeat(dl / v * (share * weight), len(ball))
            _add(out, keys[keys >= 0], w[keys >= 0])

    def updates(
        self,
        contacts: ContactSet,
        swept: SweptVolume,
        spec: GridSpec,
        params: OccupancyParams,
    ) -> tuple[np.ndarray, np.ndarray]:
        free, hit = self.evidence(contacts, swept, spec)
        return _to_updates(free, hit, params, False, 0.0, self.min_evidence)


def stereo_map(
    rays: RayBundle,
    spec: GridSpec,
    params: OccupancyParams | None = None,
    model: StereoModel | None = None,
) -> OccupancyMap:
    """The occupancy map of one stereo scan (its rays clipped to the grid)."""
    m = OccupancyMap(spec, params or OccupancyParams())
    return m.integrate(*(model or StereoModel()).updates(rays, spec, m.params))


def touch_map(
    contacts: ContactSet,
    swept: SweptVolume,
    spec: GridSpec,
    params: OccupancyParams | None = None,
    model: TouchModel | None = None,
) -> OccupancyMap:
    """The occupancy map of a touch recording (contacts and swept free space)."""
    m = OccupancyMap(spec, params or OccupancyParams())
    return m.integrate(*(model or TouchModel()).updates(contacts, swept, spec, m.params))
