"""Grasp exploration: two fingertips trace an object by contour following.

Why one file of ~980 lines: one simulation; the strokes for each primitive type share the
pinch model, the track type and the speed profile, and the driver below strings them
together.

The thumb (station 1) and the index (station 2) pinch the object roughly
antipodally and sweep along and around each primitive in turn:

- surfaces of revolution (cylinder, frustum, sphere): the pinch oscillates
  about the axis (+-75 deg) while drifting round it and sliding up and down, so
  index and thumb together cover the whole lateral surface;
- a torus segment (mug handle): the pinch closes round the tube and slides
  along the arc;
- a box: each pair of opposite faces is pinched and rastered;
- a plane (board): both faces are pinched and rastered, then the index runs
  round the rim while the thumb supports the board from below.

The recording starts with the hand at rest (about 25 cm from the object) and
an approach, moves from one stroke to the next with the fingers lifted
(transitions), has a few lift-offs (one finger leaves the surface by 1.5-3 cm
and comes back) and ends with a retreat to the rest position. Those off-surface
samples are the outliers; ``truth.json`` lists them as time intervals per
station.

Each primitive gets a share of the contact time proportional to its explored
area, except that every retrievable primitive gets at least ``min_share`` (20 %
by default) so that small parts such as a bottle's neck are well sampled.

Sensor model: the sensor sits on the fingernail ``sensor_offset_m`` above the
skin contact. Its local +z axis points from the nail through the pad into the
touched surface (the inward surface normal), so the contact point is

.. math:: c = p_{sensor} + R(\\mathrm{euler}) \\, [0, 0, d]^T

with ``R = pointshape.frames.matrix_from_euler_zyx(euler_deg, degrees=True)``.
Recorded positions are sensor positions (with tracker noise), never contacts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pointshape.errors import ConfigError, InputError
from pointshape.frames import invert_transform
from pointshape.io.recording import TrackerRecording
from pointshape.sim.noise import TrackerNoise
from pointshape.sim.objects import (
    Box,
    Cylinder,
    Frustum,
    Plane,
    Primitive,
    SimObject,
    Sphere,
    TorusSegment,
    _r,
)

#: Station numbers and finger names.
THUMB, INDEX = 1, 2
FINGERS = {THUMB: "thumb", INDEX: "index"}
#: A sample whose skin point is farther than this from the object is an outlier (m).
OUTLIER_THRESHOLD_M = 0.003
#: Fewest frames a contact stroke may have.
MIN_STROKE_FRAMES = 10

# Phase codes of every frame of every finger.
APPROACH, CONTACT, TRANSITION, LIFTOFF, RETREAT = range(5)
PHASE_NAMES = ("approach", "contact", "transition", "liftoff", "retreat")

_PINCH_AMPLITUDE = math.radians(75.0)  # half-range of the pinch's oscillation about an axis
_PINCH_DRIFT = math.radians(120.0)  # how far the pinch turns round the axis over a stroke
_PRE_CONTACT_M = 0.03  # approach/retreat pass this far off the surface
_TRANSITION_LIFT_M = 0.015  # lift of the fingers between strokes
_CLEARANCE_M = 0.005  # air paths pushed this far out of the object


# --------------------------------------------------------------------------- small helpers


@dataclass
class _Track:
    """One finger over a run of frames: skin points, outward normals, finger directions."""

    skin: np.ndarray
    normal: np.ndarray
    forward: np.ndarray


def _triangle(x: np.ndarray, half_passes: int) -> np.ndarray:
    """Triangle wave in [0, 1]: ``half_passes`` sweeps 0 -> 1 -> 0 ... over ``x`` in [0, 1]."""
    y = np.mod(np.asarray(x) * half_passes, 2.0)
    return np.where(y <= 1.0, y, 2.0 - y)


def _wobble(t: np.ndarray, rng: np.random.Generator, rms: float, max_hz: float = 0.4) -> np.ndarray:
    """Smooth random hand irregularity: three sinusoids, total RMS ``rms``."""
    freqs = rng.uniform(0.05, max_hz, 3)
    phases = rng.uniform(0.0, 2.0 * math.pi, 3)
    amp = rms * math.sqrt(2.0 / 3.0)
    return amp * np.sin(2.0 * math.pi * freqs[None, :] * t[:, None] + phases[None, :]).sum(axis=1)


def _half_passes(
    duration: float, speed: float, length: float, start_lo: bool, end_lo: bool | None
) -> int:
    """Number of sweeps over ``length`` at ``speed``; parity set so the sweep ends where asked."""
    m = max(1, int(round(duration * speed / max(length, 1e-9))))
    if end_lo is not None:
        want_odd = start_lo != end_lo
        if (m % 2 == 1) != want_odd:
            m += 1 if (m == 1 or not want_odd) else -1
            m = max(m, 1)
    return m


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def _polyline(waypoints: list[np.ndarray], fractions: list[float], tau: np.ndarray) -> np.ndarray:
    """Positions along waypoints, each segment with a minimum-jerk profile over its time."""
    bounds = np.concatenate([[0.0], np.cumsum(fractions)])
    bounds /= bounds[-1]
    out = np.empty((tau.shape[0], 3))
    for k, tk in enumerate(tau):
        i = min(int(np.searchsorted(bounds, tk, side="right")) - 1, len(fractions) - 1)
        i = max(i, 0)
        local = (tk - bounds[i]) / (bounds[i + 1] - bounds[i])
        out[k] = waypoints[i] + _min_jerk(np.array([local]))[0] * (waypoints[i + 1] - waypoints[i])
    return out


def sensor_rotation(normal: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Sensor-to-world rotations from outward surface normals and finger directions.

    The sensor's +z is the inward normal (``-normal``); +x is ``forward`` made
    perpendicular to it (the direction the finger points); +y completes a
    right-handed frame.

    Parameters
    ----------
    normal, forward : ndarray, shape (n, 3)

    Returns
    -------
    R : ndarray, shape (n, 3, 3)
        Columns are the sensor axes in the world frame.
    """
    z = -np.asarray(normal, dtype=np.float64)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    f = np.asarray(forward, dtype=np.float64)
    x = f - (f * z).sum(axis=1, keepdims=True) * z
    bad = np.linalg.norm(x, axis=1) < 1e-6
    if bad.any():  # finger direction along the normal: any perpendicular will do
        alt = np.where(np.abs(z[bad, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        x[bad] = alt - (alt * z[bad]).sum(axis=1, keepdims=True) * z[bad]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


# --------------------------------------------------------------------------- strokes per primitive

StrokeFn = Callable[
    [int, float, np.random.Generator, np.ndarray, np.ndarray | None, bool, float],
    tuple[_Track, _Track],
]


def _stroke_revolved(
    prim: Cylinder | Frustum | Sphere,
    n: int,
    rate: float,
    rng: np.random.Generator,
    start: np.ndarray,
    end: np.ndarray | None,
    first: bool,
    speed: float,
) -> tuple[_Track, _Track]:
    """Pinch across a surface of revolution, oscillating round it and sweeping along it."""
    t = np.arange(n) / rate
    duration = n / rate
    x = t / duration
    is_sphere = isinstance(prim, Sphere)
    if is_sphere:
        lo, hi = np.radians(prim.polar_range_deg)
        r_mean = prim.radius * math.sin(0.5 * (lo + hi))
        sweep_len = prim.radius * (hi - lo)
    else:
        lo, hi = prim.s_limits()
        r_mean = float(np.mean(prim.radius_at(np.array([lo, hi]))))
        sweep_len = hi - lo
    theta_s, along_s = prim.angle_of(start)
    start_lo = abs(along_s - lo) <= abs(along_s - hi)
    end_lo = None
    if end is not None:
        _, along_e = prim.angle_of(end)
        end_lo = abs(along_e - lo) <= abs(along_e - hi)
    m = _half_passes(duration, 0.3 * speed, sweep_len, start_lo, end_lo)
    u = _triangle(x, m)
    if not start_lo:
        u = 1.0 - u
    # The first stroke pinches across the approach direction (fingers wrap round the sides).
    theta0 = theta_s + (math.pi / 2.0 if first else 0.0)
    freq = float(np.clip(speed / (2.0 * math.pi * _PINCH_AMPLITUDE * r_mean), 0.1, 0.7))
    drift = _PINCH_DRIFT * (1.0 if rng.random() < 0.5 else -1.0)
    theta_i = (
        theta0
        + drift * x
        + _PINCH_AMPLITUDE * np.sin(2.0 * math.pi * freq * t)
        + _wobble(t, rng, math.radians(4.0))
    )
    theta_t = theta_i + math.pi + _wobble(t, rng, math.radians(8.0))
    along_i = lo + (hi - lo) * u
    wob = (0.003 / prim.radius) if is_sphere else 0.003
    along_i = np.clip(along_i + _wobble(t, rng, wob), lo, hi)
    along_t = np.clip(along_i + _wobble(t, rng, 1.3 * wob), lo, hi)
    skin_i, normal_i = prim.surface(theta_i, along_i)
    skin_t, normal_t = prim.surface(theta_t, along_t)
    # Both fingers point the same way, round the object (horizontal for an upright one).
    forward = np.cross(prim.axis, normal_i)
    return _Track(skin_i, normal_i, forward), _Track(skin_t, normal_t, forward.copy())


def _stroke_torus(
    prim: TorusSegment,
    n: int,
    rate: float,
    rng: np.random.Generator,
    start: np.ndarray,
    end: np.ndarray | None,
    first: bool,
    speed: float,
) -> tuple[_Track, _Track]:
    """Pinch round the tube of a handle, sliding along its arc."""
    t = np.arange(n) / rate
    duration = n / rate
    x = t / duration
    lo, hi = prim.alpha_limits()

    def alpha_of(p: np.ndarray) -> float:
        d = np.asarray(p) - prim.center
        side = np.cross(prim.axis, prim.arc_mid)
        return math.atan2(d @ side, d @ prim.arc_mid)

    a_s = alpha_of(start)
    start_lo = abs(a_s - lo) <= abs(a_s - hi)
    end_lo = None if end is None else abs(alpha_of(end) - lo) <= abs(alpha_of(end) - hi)
    m = _half_passes(duration, 0.3 * speed, prim.major_radius * (hi - lo), start_lo, end_lo)
    u = _triangle(x, m)
    alpha = lo + (hi - lo) * (u if start_lo else 1.0 - u)
    amp = math.radians(70.0)
    freq = float(np.clip(speed / (2.0 * math.pi * amp * prim.minor_radius), 0.1, 0.7))
    beta_i = (
        math.pi * x * (1.0 if rng.random() < 0.5 else -1.0)
        + amp * np.sin(2.0 * math.pi * freq * t)
        + _wobble(t, rng, math.radians(5.0))
    )
    beta_t = beta_i + math.pi + _wobble(t, rng, math.radians(8.0))
    alpha_t = np.clip(alpha + _wobble(t, rng, math.radians(3.0)), lo, hi)
    tracks = []
    for a, b in ((alpha, beta_i), (alpha_t, beta_t)):
        skin, normal = prim.surface(a, b)
        # Fingers wrap round the tube: they point along its circumference.
        u = prim.surface(a, np.zeros_like(a))[1]
        forward = -np.sin(b)[:, None] * u + np.cos(b)[:, None] * prim.axis
        tracks.append(_Track(skin, normal, forward))
    return tracks[0], tracks[1]


def _raster(
    n: int,
    rate: float,
    rng: np.random.Generator,
    half: np.ndarray,
    start_local: np.ndarray,
    speed: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A zig-zag over a rectangle ``[-half[0], half[0]] x [-half[1], half[1]]``."""
    t = np.arange(n) / rate
    duration = n / rate
    x = t / duration
    mu = max(1, int(round(duration * 0.7 * speed / (2.0 * half[0]))))
    mv = max(1, int(round(duration * 0.15 * speed / (2.0 * half[1]))))
    uu = _triangle(x, mu)
    vv = _triangle(x, mv)
    if start_local[0] > 0:
        uu = 1.0 - uu
    if start_local[1] > 0:
        vv = 1.0 - vv
    u = -half[0] + 2.0 * half[0] * uu + _wobble(t, rng, 0.002)
    v = -half[1] + 2.0 * half[1] * vv + _wobble(t, rng, 0.002)
    return np.clip(u, -half[0], half[0]), np.clip(v, -half[1], half[1])


def _stroke_box_pair(
    box: Box, k: int, n: int, rate: float, rng: np.random.Generator, start: np.ndarray, speed: float
) -> tuple[_Track, _Track]:
    """Pinch two opposite faces (normal to box axis ``k``) and raster them."""
    i, j = [m for m in range(3) if m != k]
    margin = np.minimum(0.005, 0.2 * box.size[[i, j]])
    half = box.size[[i, j]] / 2.0 - margin
    local = (np.asarray(start) - box.center) @ box.rotation
    u, v = _raster(n, rate, rng, half, local[[i, j]], speed)
    t = np.arange(n) / rate
    ut = np.clip(u + _wobble(t, rng, 0.003), -half[0], half[0])
    vt = np.clip(v + _wobble(t, rng, 0.003), -half[1], half[1])
    # Fingers point along the more horizontal of the face's two axes.
    m = i if abs(box.rotation[2, i]) <= abs(box.rotation[2, j]) else j
    forward = np.broadcast_to(box.rotation[:, m], (n, 3)).copy()
    s_i, n_i = box.face(k, +1.0, u, v)
    s_t, n_t = box.face(k, -1.0, ut, vt)
    return _Track(s_i, n_i, forward), _Track(s_t, n_t, forward.copy())


def _stroke_rim(
    plane: Plane, n: int, rate: float, rng: np.random.Generator, start: np.ndarray, speed: float
) -> tuple[_Track, _Track]:
    """The index runs round the board's rim; the thumb supports it from below."""
    a, b = plane.extent[0] / 2.0, plane.extent[1] / 2.0
    R = plane.rotation
    half_t = plane.thickness / 2.0
    perimeter = 4.0 * (a + b)
    sides = np.array([2 * b, 2 * a, 2 * b, 2 * a])
    ends = np.cumsum(sides)

    def at(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.mod(p, perimeter)
        side = np.minimum(np.searchsorted(ends, p, side="right"), 3)
        off = p - np.concatenate([[0.0], ends[:-1]])[side]
        uv = np.empty((p.shape[0], 2))
        nrm = np.zeros((p.shape[0], 2))
        for s, (u0, v0, du, dv, nu, nv) in enumerate(
            ((a, -b, 0, 1, 1, 0), (a, b, -1, 0, 0, 1), (-a, b, 0, -1, -1, 0), (-a, -b, 1, 0, 0, -1))
        ):
            m = side == s
            uv[m, 0] = u0 + du * off[m]
            uv[m, 1] = v0 + dv * off[m]
            nrm[m] = (nu, nv)
        return uv, nrm

    # Start at the rim point nearest the hint.
    local = (np.asarray(start) - plane.center) @ R
    grid = np.linspace(0.0, perimeter, 400, endpoint=False)
    guv, _ = at(grid)
    p0 = grid[int(np.argmin(np.linalg.norm(guv - local[:2], axis=1)))]
    t = np.arange(n) / rate
    direction = 1.0 if rng.random() < 0.5 else -1.0
    p = p0 + direction * 0.6 * speed * t
    uv, nrm = at(p)
    z = np.clip(_wobble(t, rng, half_t / 3.0), -0.8 * half_t, 0.8 * half_t)
    skin_i = plane.center + uv[:, :1] * R[:, 0] + uv[:, 1:] * R[:, 1] + z[:, None] * R[:, 2]
    normal_i = nrm[:, :1] * R[:, 0] + nrm[:, 1:] * R[:, 1]
    inset = min(0.015, 0.4 * min(a, b))
    uv_t = uv - inset * nrm + np.column_stack([_wobble(t, rng, 0.003), _wobble(t, rng, 0.003)])
    uv_t = np.clip(uv_t, [-a, -b], [a, b])
    skin_t = plane.center + uv_t[:, :1] * R[:, 0] + uv_t[:, 1:] * R[:, 1] - half_t * R[:, 2]
    normal_t = np.broadcast_to(-R[:, 2], (n, 3)).copy()
    tangent = np.gradient(uv, axis=0)
    forward = tangent[:, :1] * R[:, 0] + tangent[:, 1:] * R[:, 1] + 1e-9 * R[:, 2]
    return _Track(skin_i, normal_i, forward), _Track(skin_t, normal_t, forward.copy())


def _stroke_plan(prim: Primitive) -> list[tuple[float, StrokeFn]]:
    """The strokes that explore one primitive: (fraction of its contact time, generator)."""
    if isinstance(prim, Cylinder | Frustum | Sphere):
        return [
            (
                1.0,
                lambda n, rate, rng, s, e, first, v: _stroke_revolved(
                    prim, n, rate, rng, s, e, first, v
                ),
            )
        ]
    if isinstance(prim, TorusSegment):
        return [
            (
                1.0,
                lambda n, rate, rng, s, e, first, v: _stroke_torus(
                    prim, n, rate, rng, s, e, first, v
                ),
            )
        ]
    if isinstance(prim, Plane):
        box = prim.as_box()
        rim = max(prim.rim_share, 0.0)
        plan = [
            (
                1.0 - rim,
                lambda n, rate, rng, s, e, first, v: _stroke_box_pair(box, 2, n, rate, rng, s, v),
            )
        ]
        if rim > 0:
            plan.append(
                (rim, lambda n, rate, rng, s, e, first, v: _stroke_rim(prim, n, rate, rng, s, v))
            )
        return plan
    if isinstance(prim, Box):
        areas = np.array([prim.face_area(k) for k in range(3)])
        shares = np.maximum(areas / areas.sum(), 0.15)
        shares /= shares.sum()
        order = np.argsort(-areas, kind="stable")
        return [
            (
                float(shares[k]),
                (
                    lambda kk: (
                        lambda n, rate, rng, s, e, first, v: _stroke_box_pair(
                            prim, kk, n, rate, rng, s, v
                        )
                    )
                )(int(k)),
            )
            for k in order
        ]
    raise InputError(f"no exploration strategy for primitive type {prim.type!r}")


def contact_shares(obj: SimObject) -> np.ndarray:
    """Share of the contact time of each primitive, shape (n_primitives,), summing to 1.

    Explicit ``share`` values are kept; the rest is split in proportion to the
    explored areas, raising every retrievable primitive to at least
    ``exploration.min_share`` (water-filling).
    """
    prims = obj.primitives
    shares = np.array([p.share if p.share is not None else np.nan for p in prims], dtype=float)
    free = np.isnan(shares)
    budget = 1.0 - np.nansum(shares)
    areas = np.array([p.area() for p in prims])
    floor = np.array([obj.exploration.min_share if p.retrievable else 0.0 for p in prims])
    fixed = ~free
    pinned = np.zeros(len(prims), dtype=bool)
    for _ in range(len(prims) + 1):
        rest = free & ~pinned
        left = budget - shares[pinned & free].sum() if pinned.any() else budget
        if not rest.any():
            break
        prop = np.where(rest, left * areas / areas[rest].sum(), 0.0)
        low = rest & (prop < floor)
        if not low.any():
            shares[rest] = prop[rest]
            break
        shares[low] = floor[low]
        pinned |= low
    shares[fixed] = [p.share for p, f in zip(prims, fixed, strict=True) if f]
    shares = np.clip(np.nan_to_num(shares), 0.0, None)
    return shares / shares.sum()


def _split_frames(total: int, fractions: np.ndarray) -> np.ndarray:
    """Integer frames per part, summing to ``total`` (largest remainders)."""
    raw = total * np.asarray(fractions, dtype=float) / np.sum(fractions)
    out = np.floor(raw).astype(int)
    for k in np.argsort(-(raw - out), kind="stable")[: total - out.sum()]:
        out[k] += 1
    return out


# --------------------------------------------------------------------------- the simulation


@dataclass
class Simulation:
    """A simulated exploration: the recording, its truth, and per-sample ground truth.

    Every per-sample array has one row per row of ``recording`` (ordered by
    frame, then station: thumb, index).

    Attributes
    ----------
    recording : TrackerRecording
        What the tracker reports: noisy sensor poses in the tracker frame, metres.
    truth : dict
        Body of ``truth.json`` (world frame, metres).
    skin : ndarray, shape (n, 3)
        Noise-free skin point under the sensor (the contact point while touching), world.
    sensor : ndarray, shape (n, 3)
        Noise-free sensor position, world.
    sensor2world : ndarray, shape (n, 3, 3)
        Noise-free sensor orientation.
    phase : ndarray of int, shape (n,)
        Index into :data:`PHASE_NAMES`.
    primitive : ndarray of int, shape (n,)
        Index of the touched primitive in ``obj.primitives`` (-1 when not touching).
    outlier : ndarray of bool, shape (n,)
        Skin point farther than :data:`OUTLIER_THRESHOLD_M` from the object.
    speed : ndarray, shape (n,)
        Noise-free sensor speed (m/s) that set the noise.
    position_std : ndarray, shape (n,)
        Per-axis standard deviation (m) of the position noise applied.
    position_error : ndarray, shape (n, 3)
        The noise added (world frame).
    """

    obj: SimObject
    recording: TrackerRecording
    truth: dict[str, Any]
    skin: np.ndarray
    sensor: np.ndarray
    sensor2world: np.ndarray
    phase: np.ndarray
    primitive: np.ndarray
    outlier: np.ndarray
    speed: np.ndarray
    position_std: np.ndarray
    position_error: np.ndarray
    noise: TrackerNoise = field(default_factory=TrackerNoise)

    def contacts_from_recording(self, sensor_offset_m: float | None = None) -> np.ndarray:
        """Contact points recomputed from the recorded (noisy) poses, world frame, (n, 3)."""
        from pointshape.frames import matrix_from_euler_zyx, transform_points

        d = self.truth["sensor_offset_m"][2] if sensor_offset_m is None else sensor_offset_m
        R = matrix_from_euler_zyx(self.recording.euler_deg, degrees=True)
        p = self.recording.position + d * R[:, :, 2]
        return transform_points(self.obj.tracker2world, p)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) index pairs of the runs of True in a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _sdf_gradient(obj: SimObject, points: np.ndarray) -> np.ndarray:
    """Unit gradient of the object's signed distance (central differences), shape (n, 3)."""
    h = 1e-6
    grad = np.column_stack(
        [(obj.sdf(points + h * e) - obj.sdf(points - h * e)) / (2 * h) for e in np.eye(3)]
    )
    g = np.linalg.norm(grad, axis=1, keepdims=True)
    return np.where(g > 1e-9, grad / np.maximum(g, 1e-12), [[0.0, 0.0, 1.0]])


def _push_out(
    obj: SimObject, points: np.ndarray, clearance: float, tol: float = 1e-4
) -> np.ndarray:
    """Move the points that are inside the object to ``clearance`` outside it.

    Follows the numerical gradient of the object's signed distance (a few
    Newton steps); points already outside are left alone. With ``clearance=0``
    it projects points onto the object's surface.
    """
    p = points.copy()
    todo = obj.sdf(p) < 0.0
    for _ in range(30):
        if not todo.any():
            break
        q = p[todo]
        p[todo] = q + (clearance - obj.sdf(q))[:, None] * _sdf_gradient(obj, q)
        idx = np.flatnonzero(todo)
        todo[idx] = obj.sdf(p[idx]) < clearance - tol
    return p


def simulate_exploration(
    obj: SimObject,
    duration_s: float = 60.0,
    rate_hz: float = 15.0,
    sensor_offset_m: float = 0.006,
    seed: int = 0,
    noise: TrackerNoise | None = None,
) -> Simulation:
    """Simulate a two-finger grasp exploration of ``obj`` and what the tracker records.

    Parameters
    ----------
    obj : SimObject
        The object (:func:`pointshape.sim.load_object`).
    duration_s : float
        Length of the recording (s); 60 s in the paper.
    rate_hz : float
        Frame rate (Hz); 15 Hz in the paper.
    sensor_offset_m : float
        Distance from the skin contact to the sensor on the fingernail (m).
    seed : int
        Seed of every random choice; the same seed gives the same simulation.
    noise : TrackerNoise, optional
        Error model; default from the object's ``noise`` section.

    Returns
    -------
    Simulation
        ``recording`` has ``2 * round(duration_s * rate_hz)`` samples.

    Raises
    ------
    ConfigError
        If the duration is too short for the approach, retreat, transitions and strokes.
    """
    for name, v, lo, hi in (
        ("duration_s", duration_s, 0.0, 3600.0),
        ("rate_hz", rate_hz, 0.0, 1000.0),
        ("sensor_offset_m", sensor_offset_m, -1e-12, 0.05),
    ):
        if not (isinstance(v, int | float) and math.isfinite(v) and lo < v <= hi):
            raise ConfigError(f"{name}: expected a number in ({lo:g}, {hi:g}], got {v!r}")
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    ex = obj.exploration
    if noise is None:
        noise = TrackerNoise(
            obj.noise.floor_rms_m, obj.noise.rms_per_speed_s, obj.noise.orientation_std_deg
        )
    streams = np.random.SeedSequence(int(seed)).spawn(4)
    rng_path, rng_lift, rng_pos, rng_rot = (np.random.default_rng(s) for s in streams)

    n_frames = int(round(duration_s * rate_hz))
    n_app = max(2, int(round(ex.approach_s * rate_hz)))
    n_ret = max(2, int(round(ex.retreat_s * rate_hz)))
    n_tr = max(2, int(round(ex.transition_s * rate_hz)))

    plans = [_stroke_plan(p) for p in obj.primitives]
    n_strokes = sum(len(p) for p in plans)
    n_contact = n_frames - n_app - n_ret - n_tr * (n_strokes - 1)
    needed = n_app + n_ret + n_tr * (n_strokes - 1) + MIN_STROKE_FRAMES * n_strokes
    if n_contact < MIN_STROKE_FRAMES * n_strokes:
        raise ConfigError(
            f"duration {duration_s:g} s at {rate_hz:g} Hz gives {n_frames} frames; object "
            f"{obj.name!r} needs at least {needed} (approach, retreat, {n_strokes} contact "
            f"stroke(s) of {MIN_STROKE_FRAMES} or more frames and the moves between them): "
            f"use a duration of at least {math.ceil(needed / rate_hz)} s"
        )
    prim_frames = _split_frames(n_contact, contact_shares(obj))
    strokes: list[tuple[int, int, StrokeFn]] = []  # (primitive index, frames, generator)
    for pi, plan in enumerate(plans):
        per = _split_frames(int(prim_frames[pi]), np.array([f for f, _ in plan]))
        strokes += [(pi, int(k), fn) for k, (_, fn) in zip(per, plan, strict=True)]
    short = [k for _, k, _ in strokes if k < MIN_STROKE_FRAMES]
    if short:  # a tiny share: take frames from the longest stroke
        for si, (pi, k, fn) in enumerate(strokes):
            if k < MIN_STROKE_FRAMES:
                longest = int(np.argmax([s[1] for s in strokes]))
                give = MIN_STROKE_FRAMES - k
                lp, lk, lf = strokes[longest]
                strokes[longest] = (lp, lk - give, lf)
                strokes[si] = (pi, MIN_STROKE_FRAMES, fn)

    center = obj.center
    up = np.array([0.0, 0.0, 1.0])
    rest = (
        np.asarray(ex.rest_position, dtype=float)
        if ex.rest_position is not None
        else center + np.array([-0.20, -0.08, 0.12])
    )
    rest_skin = {INDEX: rest + 0.02 * up, THUMB: rest - 0.02 * up}

    skin = {f: np.full((n_frames, 3), np.nan) for f in FINGERS}
    normal = {f: np.full((n_frames, 3), np.nan) for f in FINGERS}
    forward = {f: np.full((n_frames, 3), np.nan) for f in FINGERS}
    rot = {f: np.full((n_frames, 3, 3), np.nan) for f in FINGERS}
    phase = {f: np.full(n_frames, CONTACT, dtype=np.int64) for f in FINGERS}
    prim_of = {f: np.full(n_frames, -1, dtype=np.int64) for f in FINGERS}

    # Contact strokes, one after the other, each starting where the previous one ended.
    spans = []
    frame = n_app
    hint = rest_skin[INDEX]
    for si, (pi, k, fn) in enumerate(strokes):
        nxt = obj.primitives[strokes[si + 1][0]].center_point if si + 1 < len(strokes) else rest
        idx_tr, thb_tr = fn(k, rate_hz, rng_path, hint, nxt, si == 0, ex.speed)
        sl = slice(frame, frame + k)
        for f, tr in ((INDEX, idx_tr), (THUMB, thb_tr)):
            skin[f][sl], normal[f][sl], forward[f][sl] = tr.skin, tr.normal, tr.forward
            prim_of[f][sl] = pi
        spans.append((pi, frame, frame + k - 1))
        hint = idx_tr.skin[-1]
        frame += k + (n_tr if si + 1 < len(strokes) else 0)

    # Where a primitive runs into another (a handle's foot on a mug), the finger slides over
    # the junction: contacts inside another solid go onto the union's surface.
    for f in FINGERS:
        on = prim_of[f] >= 0
        pts = skin[f][on]
        inside = obj.sdf(pts) < -1e-6
        if inside.any():
            moved = _push_out(obj, pts[inside], 0.0, tol=1e-11)
            sub = np.flatnonzero(on)[inside]
            skin[f][sub] = moved
            normal[f][sub] = _sdf_gradient(obj, moved)
            prim_of[f][sub] = np.argmin(np.abs(obj.distances(moved)), axis=1)
        rot[f][on] = sensor_rotation(normal[f][on], forward[f][on])

    def air(
        f: int,
        a: int,
        b: int,
        waypoints: list[np.ndarray],
        fractions: list[float],
        R0: np.ndarray,
        R1: np.ndarray,
        tau: np.ndarray,
        kind: int,
    ) -> None:
        frames = np.arange(a, b + 1)
        skin[f][frames] = _polyline(waypoints, fractions, tau)
        s = _min_jerk(tau)
        rot[f][frames] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([R0, R1])))(s).as_matrix()
        phase[f][frames] = kind

    first_c, last_c = spans[0][1], spans[-1][2]
    for f in FINGERS:
        # Approach: from rest, pad facing the object, to 3 cm off the first contact, then onto it.
        p1, n1, R1 = skin[f][first_c], normal[f][first_c], rot[f][first_c]
        R_rest = sensor_rotation((rest_skin[f] - center)[None, :], up[None, :])[0]
        air(
            f,
            0,
            n_app - 1,
            [rest_skin[f], p1 + _PRE_CONTACT_M * n1, p1],
            [0.75, 0.25],
            R_rest,
            R1,
            np.arange(n_app) / n_app,
            APPROACH,
        )
        # Transitions: lift, move over, put down.
        for (_, _, e0), (_, s1, _) in zip(spans[:-1], spans[1:], strict=True):
            p0, q0 = skin[f][e0], normal[f][e0]
            p1, q1 = skin[f][s1], normal[f][s1]
            k = s1 - e0 - 1
            air(
                f,
                e0 + 1,
                s1 - 1,
                [p0, p0 + _TRANSITION_LIFT_M * q0, p1 + _TRANSITION_LIFT_M * q1, p1],
                [0.25, 0.5, 0.25],
                rot[f][e0],
                rot[f][s1],
                np.arange(1, k + 1) / (k + 1),
                TRANSITION,
            )
        # Retreat: off the surface, back to rest.
        pL, nL = skin[f][last_c], normal[f][last_c]
        R_rest = sensor_rotation((rest_skin[f] - center)[None, :], up[None, :])[0]
        air(
            f,
            last_c + 1,
            n_frames - 1,
            [pL, pL + _PRE_CONTACT_M * nL, rest_skin[f]],
            [0.3, 0.7],
            rot[f][last_c],
            R_rest,
            np.arange(1, n_ret + 1) / n_ret,
            RETREAT,
        )

    # Lift-offs: one finger leaves the surface along its normal and comes back.
    liftoffs = []
    margin = int(round(0.7 * rate_hz))
    taken = np.zeros(n_frames, dtype=bool)
    lengths = np.array([e - s + 1 for _, s, e in spans], dtype=float)
    for _ in range(ex.n_liftoffs):
        for _try in range(200):
            L = max(3, int(round(rng_lift.uniform(*ex.liftoff_s) * rate_hz)))
            ok = lengths >= L + 2 * margin
            if not ok.any():
                break
            w = np.where(ok, lengths, 0.0)
            si = int(rng_lift.choice(len(spans), p=w / w.sum()))
            _, s0, e0 = spans[si]
            a = int(rng_lift.integers(s0 + margin, e0 - margin - L + 2))
            b = a + L - 1
            if taken[max(a - margin, 0) : b + margin + 1].any():
                continue
            f = THUMB if rng_lift.random() < 0.5 else INDEX
            height = float(rng_lift.uniform(*ex.liftoff_height))
            frames = np.arange(a, b + 1)
            bump = np.sin(math.pi * np.arange(1, L + 1) / (L + 1))
            skin[f][frames] += height * bump[:, None] * normal[f][frames]
            phase[f][frames] = LIFTOFF
            prim_of[f][frames] = -1
            taken[a : b + 1] = True
            liftoffs.append((f, a, b))
            break

    # Air paths must not pass through the object.
    for f in FINGERS:
        off = phase[f] != CONTACT
        skin[f][off] = _push_out(obj, skin[f][off], _CLEARANCE_M)

    # Sensor on the nail: contact = sensor + R [0, 0, d]  =>  sensor = skin - d * z_sensor.
    dt = 1.0 / rate_hz
    order = [THUMB, INDEX]
    sensor = {f: skin[f] - sensor_offset_m * rot[f][:, :, 2] for f in order}
    speed = {f: np.linalg.norm(np.gradient(sensor[f], dt, axis=0), axis=1) for f in order}

    # Interleave: frame-major, thumb then index.
    def inter(d: dict[int, np.ndarray]) -> np.ndarray:
        arr = np.stack([d[f] for f in order], axis=1)
        return arr.reshape((-1,) + arr.shape[2:])

    skin_all, sensor_all, rot_all = inter(skin), inter(sensor), inter(rot)
    phase_all, prim_all, speed_all = inter(phase), inter(prim_of), inter(speed)
    n = skin_all.shape[0]
    station = np.tile(np.array(order, dtype=np.int64), n_frames)
    frame_no = np.repeat(np.arange(n_frames, dtype=np.int64), len(order))
    time = frame_no / rate_hz

    err = noise.sample_positions(speed_all, rng_pos)
    std = noise.std(speed_all)
    rot_noisy = rot_all @ noise.sample_rotations(n, rng_rot)
    world2tracker = invert_transform(obj.tracker2world)
    pos_tracker = (sensor_all + err) @ world2tracker[:3, :3].T + world2tracker[:3, 3]
    euler = Rotation.from_matrix(world2tracker[:3, :3] @ rot_noisy).as_euler("ZYX", degrees=True)
    recording = TrackerRecording(
        station=station, position=pos_tracker, euler_deg=euler, time=time, frame=frame_no
    )

    dist = obj.sdf(skin_all)
    outlier = (dist > OUTLIER_THRESHOLD_M) & (phase_all != CONTACT)

    truth = _truth(
        obj,
        duration_s,
        rate_hz,
        sensor_offset_m,
        seed,
        noise,
        n_frames,
        spans,
        liftoffs,
        n_app,
        n_ret,
        station,
        frame_no,
        phase_all,
        prim_all,
        outlier,
    )
    return Simulation(
        obj=obj,
        recording=recording,
        truth=truth,
        skin=skin_all,
        sensor=sensor_all,
        sensor2world=rot_all,
        phase=phase_all,
        primitive=prim_all,
        outlier=outlier,
        speed=speed_all,
        position_std=std,
        position_error=err,
        noise=noise,
    )


def _truth(
    obj: SimObject,
    duration_s: float,
    rate_hz: float,
    d: float,
    seed: int,
    noise: TrackerNoise,
    n_frames: int,
    spans: list[tuple[int, int, int]],
    liftoffs: list[tuple[int, int, int]],
    n_app: int,
    n_ret: int,
    station: np.ndarray,
    frame_no: np.ndarray,
    phase: np.ndarray,
    prim: np.ndarray,
    outlier: np.ndarray,
) -> dict[str, Any]:
    def t(k: int) -> float:
        return _r(k / rate_hz)

    primitives = []
    for i, p in enumerate(obj.primitives):
        entry = p.truth()
        entry["n_samples"] = int(np.sum(prim == i))
        primitives.append(entry)
    phases = [
        {
            "kind": "approach",
            "start_frame": 0,
            "end_frame": n_app - 1,
            "start_s": 0.0,
            "end_s": t(n_app - 1),
            "stations": [THUMB, INDEX],
        }
    ]
    for k, (pi, a, b) in enumerate(spans):
        if k > 0:
            pa = spans[k - 1][2] + 1
            phases.append(
                {
                    "kind": "transition",
                    "start_frame": pa,
                    "end_frame": a - 1,
                    "start_s": t(pa),
                    "end_s": t(a - 1),
                    "stations": [THUMB, INDEX],
                }
            )
        phases.append(
            {
                "kind": "contact",
                "primitive": obj.primitives[pi].name,
                "start_frame": a,
                "end_frame": b,
                "start_s": t(a),
                "end_s": t(b),
                "stations": [THUMB, INDEX],
            }
        )
    phases.append(
        {
            "kind": "retreat",
            "start_frame": n_frames - n_ret,
            "end_frame": n_frames - 1,
            "start_s": t(n_frames - n_ret),
            "end_s": t(n_frames - 1),
            "stations": [THUMB, INDEX],
        }
    )
    for f, a, b in sorted(liftoffs, key=lambda x: x[1]):
        phases.append(
            {
                "kind": "liftoff",
                "start_frame": a,
                "end_frame": b,
                "start_s": t(a),
                "end_s": t(b),
                "stations": [f],
            }
        )
    intervals = []
    for f in (THUMB, INDEX):
        m = station == f
        frames, out, ph = frame_no[m], outlier[m], phase[m]
        for a, b in _runs(out):
            intervals.append(
                {
                    "station": f,
                    "finger": FINGERS[f],
                    "kind": PHASE_NAMES[ph[a]],
                    "start_frame": int(frames[a]),
                    "end_frame": int(frames[b]),
                    "start_s": t(int(frames[a])),
                    "end_s": t(int(frames[b])),
                }
            )
    intervals.sort(key=lambda x: (x["start_frame"], x["station"]))
    return {
        "object": obj.name,
        "units": "m",
        "frame": "world",
        "seed": int(seed),
        "sensor_offset_m": [0.0, 0.0, _r(float(d))],
        "sample_rate_hz": _r(float(rate_hz)),
        "duration_s": _r(float(duration_s)),
        "n_frames": int(n_frames),
        "n_samples": int(station.shape[0]),
        "stations": {str(THUMB): FINGERS[THUMB], str(INDEX): FINGERS[INDEX]},
        "tracker2world": _r(obj.tracker2world),
        "noise": {
            "model": "3-D RMS = sqrt(floor_rms_m^2 + (rms_per_speed_s * speed)^2); "
            "per axis = RMS / sqrt(3)",
            "floor_rms_m": _r(noise.floor_rms_m),
            "rms_per_speed_s": _r(noise.rms_per_speed_s),
            "orientation_std_deg": _r(noise.orientation_std_deg),
        },
        "primitives": primitives,
        "outlier_threshold_m": OUTLIER_THRESHOLD_M,
        "n_outlier_samples": int(outlier.sum()),
        "outlier_intervals_s": intervals,
        "phases": phases,
    }
