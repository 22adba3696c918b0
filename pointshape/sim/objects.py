"""Simulated objects: compositions of surface primitives, loaded from YAML.

Why one file of ~910 lines: each primitive sits beside the YAML schema class that builds it,
so a new primitive is one edit in one place.

An object file (``configs/objects/*.yaml``) gives its primitives in the object's
own frame and a pose (position + intrinsic z-y'-x'' Euler angles) that places
the object in the world frame. **Every length in an object file is in metres**
and every angle in degrees (keys ending in ``_deg``). :func:`load_object`
validates the file (all problems at once, each as ``file:line: key.path:
message``) and returns a :class:`SimObject` whose primitives are in the world
frame.

Primitive types
---------------
``cylinder``  lateral surface of a finite cylinder (``center`` = midpoint of the axis segment)
``frustum``   lateral surface of a cone frustum (``radius_bottom`` at ``center - axis h/2``)
``sphere``    sphere, explored between two polar angles about its ``axis``
``torus``     a segment (arc) of a torus tube, e.g. a mug handle
``box``       the six faces of a box
``plane``     a flat board: both faces and the rim of a ``thickness``-thick slab

Each primitive has a signed distance to its solid (:meth:`sdf`, negative
inside), its explored surface area (:meth:`area`), the closed-form surface
parametrisation the exploration traces (:meth:`surface`) and its description
for ``truth.json`` (:meth:`truth`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from pointshape.errors import ConfigError, InputError
from pointshape.frames import check_transform, matrix_from_euler_zyx
from pointshape.io.yamlio import Lines, format_validation_error, line_of, load_mapping

#: Largest length accepted in an object file (metres): objects are hand-held, so a
#: bigger number is almost certainly centimetres or millimetres by mistake.
MAX_LENGTH_M = 2.0
#: Types the shape retrieval can return; other primitives are ``retrievable: false``.
RETRIEVABLE_TYPES = ("sphere", "cylinder", "plane")


# --------------------------------------------------------------------------- geometry helpers


def _unit(v: np.typing.ArrayLike) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise InputError(f"Expected a non-zero direction, got {v.tolist()}")
    return v / n


def perpendicular_basis(axis: np.typing.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``e1, e2`` with ``(e1, e2, axis)`` right-handed orthonormal.

    Deterministic: ``e1`` is the world x axis (or y if ``axis`` is near x) made
    perpendicular to ``axis``.
    """
    a = _unit(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(ref - (ref @ a) * a)
    e2 = np.cross(a, e1)
    return e1, e2


def _sdf_convex_polygon_2d(q: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance of 2-D points ``q`` (n, 2) to a convex polygon (counter-clockwise)."""
    d = np.full(q.shape[0], np.inf)
    inside = np.ones(q.shape[0], dtype=bool)
    for i in range(len(vertices)):
        a, b = vertices[i], vertices[(i + 1) % len(vertices)]
        ab = b - a
        aq = q - a
        t = np.clip(aq @ ab / (ab @ ab), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(aq - t[:, None] * ab, axis=1))
        inside &= (ab[0] * aq[:, 1] - ab[1] * aq[:, 0]) >= 0.0
    return np.where(inside, -d, d)


def _sdf_box(
    points: np.ndarray, center: np.ndarray, rotation: np.ndarray, size: np.ndarray
) -> np.ndarray:
    q = np.abs((points - center) @ rotation) - size / 2.0
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def _as_points(points: np.typing.ArrayLike) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"Expected points of shape (n_points, 3), got shape {p.shape}")
    return p


def _r(x: Any) -> Any:
    """Round floats for truth.json (nanometres are plenty; keeps the file readable)."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, list | tuple):
        return [_r(v) for v in x]
    if isinstance(x, float):
        v = round(x, 9)
        return 0.0 if v == 0.0 else v
    return x


# ---------------------------------------------------------------- primitives (world frame)


@dataclass(frozen=True, eq=False)
class Primitive:
    """Common part of every primitive: name, retrievability, share of exploration time."""

    name: str
    retrievable: bool
    #: Fraction of the contact time spent on this primitive (None: from the area).
    share: float | None

    type: str = field(default="", init=False)

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Signed distance (m) of points, shape (n, 3), to the solid; negative inside."""
        raise NotImplementedError

    def area(self) -> float:
        """Area (m^2) of the part of the surface that is explored."""
        raise NotImplementedError

    def truth(self) -> dict[str, Any]:
        """Description for ``truth.json`` (metres, world frame, unit directions)."""
        raise NotImplementedError

    @property
    def center_point(self) -> np.ndarray:
        return np.asarray(self.center, dtype=np.float64)  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)
class _Revolved(Primitive):
    """Shared code of cylinder and frustum: a solid of revolution about ``axis``."""

    center: np.ndarray
    axis: np.ndarray
    height: float
    #: Explored part of the height, fractions from the bottom (0) to the top (1).
    explore_range: tuple[float, float]

    def radius_at(self, s: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @property
    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        return perpendicular_basis(self.axis)

    def s_limits(self) -> tuple[float, float]:
        """Explored axial coordinates (m from ``center``)."""
        lo, hi = self.explore_range
        return (-0.5 + lo) * self.height, (-0.5 + hi) * self.height

    def surface(self, theta: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points and outward unit normals at angle ``theta`` (rad) and axial offset ``s`` (m).

        Returns
        -------
        points, normals : ndarray, shape (n, 3)
        """
        theta = np.asarray(theta, dtype=np.float64)
        s = np.asarray(s, dtype=np.float64)
        e1, e2 = self.basis
        radial = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
        r = self.radius_at(s)
        points = self.center + s[:, None] * self.axis + r[:, None] * radial
        slope = (
            self.radius_at(np.array([0.5 * self.height]))[0]
            - self.radius_at(np.array([-0.5 * self.height]))[0]
        ) / self.height
        normals = (radial - slope * self.axis) / math.sqrt(1.0 + slope * slope)
        return points, normals

    def angle_of(self, point: np.ndarray) -> tuple[float, float]:
        """Angle (rad) about the axis and axial offset (m) of a point."""
        e1, e2 = self.basis
        d = np.asarray(point, dtype=np.float64) - self.center
        return math.atan2(d @ e2, d @ e1), float(d @ self.axis)

    def _profile(self) -> np.ndarray:
        h2 = self.height / 2.0
        rb, rt = self.radius_at(np.array([-h2, h2]))
        # The cross-section mirrored about the axis: exact SDF of the solid of revolution.
        return np.array([[-rb, -h2], [rb, -h2], [rt, h2], [-rt, h2]])

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        p = _as_points(points) - self.center
        s = p @ self.axis
        rho = np.linalg.norm(p - s[:, None] * self.axis, axis=1)
        return _sdf_convex_polygon_2d(np.column_stack([rho, s]), self._profile())


@dataclass(frozen=True, eq=False)
class Cylinder(_Revolved):
    """Lateral surface of a finite cylinder; ``center`` is the midpoint of its axis segment."""

    radius: float = 0.0

    type: str = field(default="cylinder", init=False)

    def radius_at(self, s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(s), self.radius)

    def area(self) -> float:
        lo, hi = self.explore_range
        return 2.0 * math.pi * self.radius * self.height * (hi - lo)

    def truth(self) -> dict[str, Any]:
        return {
            "type": "cylinder",
            "name": self.name,
            "center": _r(self.center),
            "axis": _r(self.axis),
            "radius": _r(self.radius),
            "height": _r(self.height),
            "retrievable": self.retrievable,
        }


@dataclass(frozen=True, eq=False)
class Frustum(_Revolved):
    """Lateral surface of a cone frustum (e.g. a bottle's shoulder)."""

    radius_bottom: float = 0.0
    radius_top: float = 0.0

    type: str = field(default="frustum", init=False)

    def radius_at(self, s: np.ndarray) -> np.ndarray:
        f = np.asarray(s, dtype=np.float64) / self.height + 0.5
        return self.radius_bottom + (self.radius_top - self.radius_bottom) * f

    def area(self) -> float:
        lo, hi = self.explore_range
        slant = math.hypot(self.height, self.radius_bottom - self.radius_top)
        return math.pi * (self.radius_bottom + self.radius_top) * slant * (hi - lo)

    def truth(self) -> dict[str, Any]:
        return {
            "type": "frustum",
            "name": self.name,
            "center": _r(self.center),
            "axis": _r(self.axis),
            "radius_bottom": _r(self.radius_bottom),
            "radius_top": _r(self.radius_top),
            "height": _r(self.height),
            "retrievable": self.retrievable,
        }


@dataclass(frozen=True, eq=False)
class Sphere(Primitive):
    """A sphere, explored between polar angles ``polar_range_deg`` measured from ``axis``."""

    center: np.ndarray
    radius: float
    axis: np.ndarray
    polar_range_deg: tuple[float, float]

    type: str = field(default="sphere", init=False)

    def surface(self, theta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points and outward normals at azimuth ``theta`` and polar angle ``phi`` (rad)."""
        e1, e2 = perpendicular_basis(self.axis)
        theta = np.asarray(theta, dtype=np.float64)
        phi = np.asarray(phi, dtype=np.float64)
        n = (
            np.sin(phi)[:, None] * (np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2)
            + np.cos(phi)[:, None] * self.axis
        )
        return self.center + self.radius * n, n

    def angle_of(self, point: np.ndarray) -> tuple[float, float]:
        """Azimuth and polar angle (rad) of the direction from the centre to ``point``."""
        e1, e2 = perpendicular_basis(self.axis)
        d = np.asarray(point, dtype=np.float64) - self.center
        phi = math.atan2(math.hypot(d @ e1, d @ e2), d @ self.axis)
        return math.atan2(d @ e2, d @ e1), phi

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        return np.linalg.norm(_as_points(points) - self.center, axis=1) - self.radius

    def area(self) -> float:
        lo, hi = np.radians(self.polar_range_deg)
        return 2.0 * math.pi * self.radius**2 * (math.cos(lo) - math.cos(hi))

    def truth(self) -> dict[str, Any]:
        return {
            "type": "sphere",
            "name": self.name,
            "center": _r(self.center),
            "radius": _r(self.radius),
            "retrievable": self.retrievable,
        }


@dataclass(frozen=True, eq=False)
class TorusSegment(Primitive):
    """An arc of a torus tube (a mug handle).

    The tube's centre line is the arc of radius ``major_radius`` about ``center``
    in the plane normal to ``axis``, spanning ``arc_deg`` symmetrically about the
    direction ``arc_mid``.
    """

    center: np.ndarray
    axis: np.ndarray
    arc_mid: np.ndarray
    major_radius: float
    minor_radius: float
    arc_deg: float
    #: Degrees left unexplored at each end of the arc (where the handle meets the mug).
    arc_margin_deg: float

    type: str = field(default="torus", init=False)

    def _dir(self, alpha: np.ndarray) -> np.ndarray:
        side = np.cross(self.axis, self.arc_mid)
        return np.cos(alpha)[:, None] * self.arc_mid + np.sin(alpha)[:, None] * side

    def surface(self, alpha: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points and outward normals at arc angle ``alpha`` and tube angle ``beta`` (rad).

        ``beta = 0`` is the outside of the ring, ``beta = pi`` the inside.
        """
        alpha = np.asarray(alpha, dtype=np.float64)
        beta = np.asarray(beta, dtype=np.float64)
        u = self._dir(alpha)
        n = np.cos(beta)[:, None] * u + np.sin(beta)[:, None] * self.axis
        return self.center + self.major_radius * u + self.minor_radius * n, n

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        p = _as_points(points) - self.center
        side = np.cross(self.axis, self.arc_mid)
        alpha = np.arctan2(p @ side, p @ self.arc_mid)
        half = math.radians(self.arc_deg) / 2.0
        # Nearest point of the arc: the same angle if inside the arc, else the nearer end.
        a_clamped = np.clip(alpha, -half, half)
        best = np.full(p.shape[0], np.inf)
        for a in (a_clamped, np.full_like(alpha, -half), np.full_like(alpha, half)):
            best = np.minimum(best, np.linalg.norm(p - self.major_radius * self._dir(a), axis=1))
        return best - self.minor_radius

    def alpha_limits(self) -> tuple[float, float]:
        half = math.radians(self.arc_deg / 2.0 - self.arc_margin_deg)
        return -half, half

    def area(self) -> float:
        lo, hi = self.alpha_limits()
        return 2.0 * math.pi * self.minor_radius * self.major_radius * (hi - lo)

    def truth(self) -> dict[str, Any]:
        return {
            "type": "torus",
            "name": self.name,
            "center": _r(self.center),
            "axis": _r(self.axis),
            "arc_mid": _r(self.arc_mid),
            "major_radius": _r(self.major_radius),
            "minor_radius": _r(self.minor_radius),
            "arc_deg": _r(self.arc_deg),
            "retrievable": self.retrievable,
        }


@dataclass(frozen=True, eq=False)
class Box(Primitive):
    """The six faces of a box; ``rotation`` columns are the box axes in the world frame."""

    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray

    type: str = field(default="box", init=False)

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        return _sdf_box(_as_points(points), self.center, self.rotation, self.size)

    def face_area(self, k: int) -> float:
        """Area of one face normal to box axis ``k``."""
        i, j = [m for m in range(3) if m != k]
        return float(self.size[i] * self.size[j])

    def face(
        self, k: int, sign: float, u: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Points and outward normals on the face ``sign * axis k`` at in-face offsets (m)."""
        i, j = [m for m in range(3) if m != k]
        R = self.rotation
        n = sign * R[:, k]
        points = (
            self.center
            + sign * self.size[k] / 2.0 * R[:, k]
            + np.asarray(u)[:, None] * R[:, i]
            + np.asarray(v)[:, None] * R[:, j]
        )
        return points, np.broadcast_to(n, points.shape).copy()

    def area(self) -> float:
        return 2.0 * sum(self.face_area(k) for k in range(3))

    def truth(self) -> dict[str, Any]:
        return {
            "type": "box",
            "name": self.name,
            "center": _r(self.center),
            "rotation": _r(self.rotation),
            "size": _r(self.size),
            "retrievable": self.retrievable,
        }


@dataclass(frozen=True, eq=False)
class Plane(Primitive):
    """A flat board: a slab ``extent[0] x extent[1] x thickness`` with unit ``normal``.

    ``axis_u`` is the in-plane direction of ``extent[0]``; ``center`` is the centre
    of the slab (its mid-plane).
    """

    center: np.ndarray
    normal: np.ndarray
    axis_u: np.ndarray
    extent: tuple[float, float]
    thickness: float
    #: Fraction of the board's exploration time spent on its rim (the rest on the faces).
    rim_share: float

    type: str = field(default="plane", init=False)

    @property
    def rotation(self) -> np.ndarray:
        """Columns: ``axis_u``, ``axis_v``, ``normal`` (world frame)."""
        return np.column_stack([self.axis_u, np.cross(self.normal, self.axis_u), self.normal])

    @property
    def size(self) -> np.ndarray:
        return np.array([self.extent[0], self.extent[1], self.thickness])

    def as_box(self) -> Box:
        return Box(self.name, self.retrievable, self.share, self.center, self.rotation, self.size)

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        return _sdf_box(_as_points(points), self.center, self.rotation, self.size)

    def rim_area(self) -> float:
        return 2.0 * (self.extent[0] + self.extent[1]) * self.thickness

    def area(self) -> float:
        return 2.0 * self.extent[0] * self.extent[1] + self.rim_area()

    def truth(self) -> dict[str, Any]:
        return {
            "type": "plane",
            "name": self.name,
            "center": _r(self.center),
            "normal": _r(self.normal),
            "extent": _r(list(self.extent)),
            "thickness": _r(self.thickness),
            "extent_axes": _r([self.axis_u, self.rotation[:, 1]]),
            "retrievable": self.retrievable,
        }


# --------------------------------------------------------------------------- the YAML schema


Length = Annotated[float, Field(gt=0.0, le=MAX_LENGTH_M)]
Vec3 = tuple[float, float, float]


def _nonzero(v: Vec3) -> Vec3:
    if math.sqrt(sum(c * c for c in v)) < 1e-9:
        raise ValueError("expected a non-zero direction vector")
    return v


def _fraction_range(v: tuple[float, float]) -> tuple[float, float]:
    lo, hi = v
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"expected 0 <= low < high <= 1 (fractions of the height), got {list(v)}")
    return v


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _PrimitiveConfig(_Model):
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    #: Whether the shape retrieval is expected to return this part (default: by type).
    retrievable: bool | None = None
    #: Fraction of the contact time spent on this part (default: from its area).
    share: float | None = Field(None, gt=0.0, lt=1.0)


class CylinderConfig(_PrimitiveConfig):
    type: Literal["cylinder"]
    center: Vec3
    axis: Vec3 = (0.0, 0.0, 1.0)
    radius: Length
    height: Length
    explore_range: tuple[float, float] = (0.0, 1.0)

    _axis = field_validator("axis")(_nonzero)
    _range = field_validator("explore_range")(_fraction_range)


class FrustumConfig(_PrimitiveConfig):
    type: Literal["frustum"]
    center: Vec3
    axis: Vec3 = (0.0, 0.0, 1.0)
    radius_bottom: Length
    radius_top: Length
    height: Length
    explore_range: tuple[float, float] = (0.0, 1.0)

    _axis = field_validator("axis")(_nonzero)
    _range = field_validator("explore_range")(_fraction_range)


class SphereConfig(_PrimitiveConfig):
    type: Literal["sphere"]
    center: Vec3
    radius: Length
    #: Direction of polar angle 0 (object frame).
    axis: Vec3 = (0.0, 0.0, 1.0)
    polar_range_deg: tuple[float, float] = (15.0, 165.0)

    _axis = field_validator("axis")(_nonzero)

    @field_validator("polar_range_deg")
    @classmethod
    def _polar(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 <= v[0] < v[1] <= 180.0:
            raise ValueError(f"expected 0 <= low < high <= 180 degrees, got {list(v)}")
        return v


class TorusConfig(_PrimitiveConfig):
    type: Literal["torus"]
    center: Vec3
    axis: Vec3
    arc_mid: Vec3
    major_radius: Length
    minor_radius: Length
    arc_deg: float = Field(180.0, gt=0.0, le=360.0)
    arc_margin_deg: float = Field(20.0, ge=0.0, lt=180.0)

    _axis = field_validator("axis", "arc_mid")(_nonzero)

    @model_validator(mode="after")
    def _check(self) -> TorusConfig:
        a, m = np.asarray(self.axis), np.asarray(self.arc_mid)
        if abs(a @ m) > 1e-6 * np.linalg.norm(a) * np.linalg.norm(m):
            raise ValueError("arc_mid must be perpendicular to axis")
        if self.minor_radius >= self.major_radius:
            raise ValueError("minor_radius must be smaller than major_radius")
        if 2.0 * self.arc_margin_deg >= self.arc_deg:
            raise ValueError("arc_margin_deg leaves nothing of the arc to explore")
        return self


class BoxConfig(_PrimitiveConfig):
    type: Literal["box"]
    center: Vec3
    size: tuple[Length, Length, Length]
    euler_zyx_deg: Vec3 = (0.0, 0.0, 0.0)


class PlaneConfig(_PrimitiveConfig):
    type: Literal["plane"]
    center: Vec3
    normal: Vec3 = (0.0, 0.0, 1.0)
    #: In-plane direction of ``extent[0]`` (default: perpendicular to ``normal``, near x).
    axis_u: Vec3 | None = None
    extent: tuple[Length, Length]
    thickness: Length
    rim_share: float = Field(0.25, ge=0.0, lt=1.0)

    _normal = field_validator("normal")(_nonzero)

    @model_validator(mode="after")
    def _check(self) -> PlaneConfig:
        if self.axis_u is not None:
            n, u = np.asarray(self.normal), np.asarray(self.axis_u)
            nu = np.linalg.norm(n) * np.linalg.norm(u)
            if np.linalg.norm(u) < 1e-9 or abs(n @ u) > 1e-6 * nu:
                raise ValueError("axis_u must be a non-zero direction perpendicular to normal")
        return self


PrimitiveConfig = Annotated[
    Union[CylinderConfig, FrustumConfig, SphereConfig, TorusConfig, BoxConfig, PlaneConfig],  # noqa: UP007
    Field(discriminator="type"),
]


class PoseConfig(_Model):
    """Where the object stands: object frame -> world frame."""

    position: Vec3 = (0.0, 0.0, 0.0)
    euler_zyx_deg: Vec3 = (0.0, 0.0, 0.0)


class ExplorationConfig(_Model):
    """How the hand explores the object (see :mod:`pointshape.sim.exploration`)."""

    #: Where the hand rests before and after (world frame, m); default: 25 cm from the object.
    rest_position: Vec3 | None = None
    #: Peak fingertip speed along the surface (m/s).
    speed: float = Field(0.10, gt=0.0, le=1.0)
    approach_s: float = Field(2.0, gt=0.0, le=30.0)
    retreat_s: float = Field(2.0, gt=0.0, le=30.0)
    #: Duration of a move from one stroke to the next (fingers lifted), seconds.
    transition_s: float = Field(0.6, gt=0.0, le=10.0)
    n_liftoffs: int = Field(3, ge=0, le=50)
    liftoff_s: tuple[float, float] = (0.5, 0.9)
    liftoff_height: tuple[Length, Length] = (0.015, 0.03)
    #: Smallest share of the contact time a retrievable primitive gets.
    min_share: float = Field(0.2, ge=0.0, lt=1.0)
    #: Order in which the primitives are explored (names; default: file order).
    order: list[str] | None = None

    @field_validator("liftoff_s", "liftoff_height")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 < v[0] <= v[1]:
            raise ValueError(f"expected 0 < low <= high, got {list(v)}")
        return v


class NoiseConfig(_Model):
    """Tracker error model (see :class:`pointshape.sim.noise.TrackerNoise`)."""

    floor_rms_m: float = Field(8e-4, ge=0.0, le=0.05)
    rms_per_speed_s: float = Field(2.21e-3, ge=0.0, le=0.5)
    orientation_std_deg: float = Field(0.2, ge=0.0, le=10.0)


class ObjectConfig(_Model):
    """An object file: name, pose, primitives and optional exploration / noise settings."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    #: Length unit of the file; only metres are accepted (it is there to say so).
    units: Literal["m"] = "m"
    pose: PoseConfig = PoseConfig()
    primitives: list[PrimitiveConfig] = Field(min_length=1)
    exploration: ExplorationConfig = ExplorationConfig()
    noise: NoiseConfig = NoiseConfig()
    #: 4x4 transform from the tracker frame to the world frame (default identity).
    tracker2world: list[list[float]] | None = None


# --------------------------------------------------------------------------- the object


@dataclass(frozen=True, eq=False)
class SimObject:
    """An object to explore: primitives in the world frame plus simulation settings.

    Attributes
    ----------
    name : str
    primitives : list of Primitive
        World frame, metres.
    tracker2world : ndarray, shape (4, 4)
    exploration : ExplorationConfig
    noise : NoiseConfig
    source : Path or None
        The YAML file it came from.
    """

    name: str
    primitives: list[Primitive]
    tracker2world: np.ndarray
    exploration: ExplorationConfig
    noise: NoiseConfig
    source: Path | None = None
    description: str = ""

    def sdf(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Signed distance (m) to the union of the primitives' solids, shape (n,).

        Exact outside the object (the minimum of exact distances); negative inside.
        """
        p = _as_points(points)
        return np.min([prim.sdf(p) for prim in self.primitives], axis=0)

    def distances(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Signed distance of each point to each primitive's solid, shape (n, n_primitives)."""
        p = _as_points(points)
        return np.column_stack([prim.sdf(p) for prim in self.primitives])

    @property
    def center(self) -> np.ndarray:
        """Area-weighted mean of the primitives' centres (world frame, m)."""
        w = np.array([p.area() for p in self.primitives])
        c = np.array([p.center_point for p in self.primitives])
        return (w[:, None] * c).sum(axis=0) / w.sum()

    def index(self, name: str) -> int:
        for i, p in enumerate(self.primitives):
            if p.name == name:
                return i
        raise InputError(f"object {self.name!r} has no primitive {name!r}")


def _build_primitive(cfg: Any, object2world: np.ndarray) -> Primitive:
    R, t = object2world[:3, :3], object2world[:3, 3]

    def point(v: Vec3) -> np.ndarray:
        return R @ np.asarray(v, dtype=np.float64) + t

    def direction(v: Vec3) -> np.ndarray:
        return R @ _unit(v)

    retrievable = cfg.retrievable if cfg.retrievable is not None else cfg.type in RETRIEVABLE_TYPES
    common = (cfg.name, retrievable, cfg.share)
    if cfg.type == "cylinder":
        return Cylinder(
            *common,
            center=point(cfg.center),
            axis=direction(cfg.axis),
            height=cfg.height,
            explore_range=tuple(cfg.explore_range),
            radius=cfg.radius,
        )
    if cfg.type == "frustum":
        return Frustum(
            *common,
            center=point(cfg.center),
            axis=direction(cfg.axis),
            height=cfg.height,
            explore_range=tuple(cfg.explore_range),
            radius_bottom=cfg.radius_bottom,
            radius_top=cfg.radius_top,
        )
    if cfg.type == "sphere":
        return Sphere(
            *common,
            center=point(cfg.center),
            radius=cfg.radius,
            axis=direction(cfg.axis),
            polar_range_deg=tuple(cfg.polar_range_deg),
        )
    if cfg.type == "torus":
        return TorusSegment(
            *common,
            center=point(cfg.center),
            axis=direction(cfg.axis),
            arc_mid=direction(cfg.arc_mid),
            major_radius=cfg.major_radius,
            minor_radius=cfg.minor_radius,
            arc_deg=cfg.arc_deg,
            arc_margin_deg=cfg.arc_margin_deg,
        )
    if cfg.type == "box":
        Rb = R @ matrix_from_euler_zyx(cfg.euler_zyx_deg, degrees=True)
        return Box(
            *common,
            center=point(cfg.center),
            rotation=Rb,
            size=np.asarray(cfg.size, dtype=np.float64),
        )
    if cfg.type == "plane":
        n = _unit(cfg.normal)
        if cfg.axis_u is None:
            u, _ = perpendicular_basis(n)
        else:
            u = _unit(cfg.axis_u)
        return Plane(
            *common,
            center=point(cfg.center),
            normal=R @ n,
            axis_u=R @ u,
            extent=tuple(cfg.extent),
            thickness=cfg.thickness,
            rim_share=cfg.rim_share,
        )
    raise ConfigError(f"unknown primitive type {cfg.type!r}")  # unreachable: pydantic checks it


def object_from_mapping(
    data: Any, source: str = "<memory>", lines: Lines | None = None
) -> SimObject:
    """Validate an object description (the parsed YAML) and build the :class:`SimObject`.

    Parameters
    ----------
    data : dict
        The document, as :func:`pointshape.io.yamlio.load_mapping` returns it.
    source : str
        File name used in error messages.
    lines : dict, optional
        Line numbers of the key paths (from ``load_mapping``).

    Raises
    ------
    ConfigError
        With one ``file:line: key.path: message`` entry per problem.
    """
    lines = lines or {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}:1: expected a mapping of keys to values, got {type(data).__name__}"
        )
    try:
        cfg = ObjectConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, lines, data, tag="type")) from None

    def where(*loc: Any) -> str:
        line = line_of(lines, loc)
        return f"{source}:{line}" if line is not None else source

    problems = []
    names = [p.name for p in cfg.primitives]
    for i, name in enumerate(names):
        if name in names[:i]:
            problems.append(
                f"{where('primitives', i, 'name')}: primitives.{i}.name: "
                f"duplicate primitive name {name!r}"
            )
    explicit = sum(p.share for p in cfg.primitives if p.share is not None)
    if explicit >= 1.0:
        problems.append(
            f"{where('primitives')}: primitives: the explicit shares add up to "
            f"{explicit:g}; expected less than 1"
        )
    if cfg.exploration.order is not None:
        for i, name in enumerate(cfg.exploration.order):
            if name not in names:
                problems.append(
                    f"{where('exploration', 'order', i)}: exploration.order.{i}: "
                    f"no primitive named {name!r} (primitives: {', '.join(names)})"
                )
        if sorted(cfg.exploration.order) != sorted(set(cfg.exploration.order)):
            problems.append(
                f"{where('exploration', 'order')}: exploration.order: a primitive is listed twice"
            )
    tracker2world = np.eye(4)
    if cfg.tracker2world is not None:
        try:
            tracker2world = check_transform(cfg.tracker2world)
        except InputError as exc:
            problems.append(f"{where('tracker2world')}: tracker2world: {exc}")
    if problems:
        raise ConfigError(problems)

    R = matrix_from_euler_zyx(cfg.pose.euler_zyx_deg, degrees=True)
    object2world = np.eye(4)
    object2world[:3, :3] = R
    object2world[:3, 3] = cfg.pose.position
    prims = [_build_primitive(p, object2world) for p in cfg.primitives]
    if cfg.exploration.order is not None:
        by_name = {p.name: p for p in prims}
        prims = [by_name[n] for n in cfg.exploration.order] + [
            p for p in prims if p.name not in cfg.exploration.order
        ]
    src = None if source.startswith("<") else Path(source)
    return SimObject(
        cfg.name, prims, tracker2world, cfg.exploration, cfg.noise, src, cfg.description
    )


def load_object(path: str | Path) -> SimObject:
    """Load and validate an object file (``configs/objects/*.yaml``; metres, degrees).

    Raises
    ------
    ConfigError
        Missing file, bad YAML, or any invalid key; every problem names ``file:line``.
    """
    data, lines = load_mapping(path)
    return object_from_mapping(data, str(path), lines)


def default_objects_dir() -> Path | None:
    """``configs/objects`` of the source checkout, if there is one."""
    d = Path(__file__).resolve().parents[2] / "configs" / "objects"
    return d if d.is_dir() else None


def resolve_object(name_or_path: str | Path) -> Path:
    """A path to an object file, or the name of one in ``configs/objects`` (``wine_bottle``)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    d = default_objects_dir()
    if d is not None and re.fullmatch(r"[A-Za-z0-9_.-]+", str(name_or_path)):
        cand = d / f"{name_or_path}.yaml"
        if cand.exists():
            return cand
    known = sorted(f.stem for f in d.glob("*.yaml")) if d is not None else []
    raise ConfigError(
        f"{name_or_path}: no such object file"
        + (f"; known objects: {', '.join(known)}" if known else "")
    )


# ------------------------------------------------------------------ back from truth.json


def _truth_vec(entry: dict[str, Any], key: str, where: str, shape: tuple[int, ...] = (3,)):
    if key not in entry:
        raise ConfigError(f"{where}: missing key {key!r}")
    try:
        v = np.asarray(entry[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{key}: expected numbers, got {entry[key]!r}") from None
    if v.shape != shape or not np.isfinite(v).all():
        raise ConfigError(
            f"{where}.{key}: expected finite numbers of shape {shape}, got {entry[key]!r}"
        )
    return v


def _truth_len(entry: dict[str, Any], key: str, where: str) -> float:
    v = float(_truth_vec(entry, key, where, ()))
    if not 0.0 < v <= MAX_LENGTH_M:
        raise ConfigError(f"{where}.{key}: expected a length in (0, {MAX_LENGTH_M}] m, got {v:g}")
    return v


def primitive_from_truth(entry: Any, where: str = "primitive") -> Primitive:
    """Rebuild a world-frame primitive from its ``truth.json`` entry (:meth:`Primitive.truth`).

    The entry holds what the solid needs (its :meth:`~Primitive.sdf`); what only the
    exploration uses (explored ranges, a torus's unexplored margins) is set to the whole
    surface.

    Raises
    ------
    ConfigError
        A missing or malformed key, named as ``where.key``.
    """
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(entry).__name__}")
    kind = entry.get("type")
    name = str(entry.get("name", kind))
    common = (name, bool(entry.get("retrievable", kind in RETRIEVABLE_TYPES)), None)
    if kind in ("cylinder", "frustum"):
        center = _truth_vec(entry, "center", where)
        axis = _unit(_truth_vec(entry, "axis", where))
        height = _truth_len(entry, "height", where)
        if kind == "cylinder":
            return Cylinder(
                *common, center, axis, height, (0.0, 1.0), _truth_len(entry, "radius", where)
            )
        return Frustum(
            *common,
            center,
            axis,
            height,
            (0.0, 1.0),
            _truth_len(entry, "radius_bottom", where),
            _truth_len(entry, "radius_top", where),
        )
    if kind == "sphere":
        return Sphere(
            *common,
            _truth_vec(entry, "center", where),
            _truth_len(entry, "radius", where),
            np.array([0.0, 0.0, 1.0]),
            (0.0, 180.0),
        )
    if kind == "torus":
        return TorusSegment(
            *common,
            _truth_vec(entry, "center", where),
            _unit(_truth_vec(entry, "axis", where)),
            _unit(_truth_vec(entry, "arc_mid", where)),
            _truth_len(entry, "major_radius", where),
            _truth_len(entry, "minor_radius", where),
            float(_truth_vec(entry, "arc_deg", where, ())),
            0.0,
        )
    if kind == "box":
        R = _truth_vec(entry, "rotation", where, (3, 3))
        return Box(*common, _truth_vec(entry, "center", where), R, _truth_vec(entry, "size", where))
    if kind == "plane":
        axes = _truth_vec(entry, "extent_axes", where, (2, 3))
        ext = _truth_vec(entry, "extent", where, (2,))
        return Plane(
            *common,
            _truth_vec(entry, "center", where),
            _unit(_truth_vec(entry, "normal", where)),
            _unit(axes[0]),
            (float(ext[0]), float(ext[1])),
            _truth_len(entry, "thickness", where),
            0.25,
        )
    raise ConfigError(
        f"{where}.type: expected one of cylinder, frustum, sphere, torus, box, plane, got {kind!r}"
    )


def object_from_truth(truth: Any, source: str = "truth.json") -> SimObject:
    """The simulated object of a ``truth.json`` (tactile: top-level ``primitives``; stereo
    scene: ``object.primitives``), world frame, metres.

    Raises
    ------
    ConfigError
        No primitives, or a malformed one; messages start with ``source``.
    """
    if not isinstance(truth, dict):
        raise ConfigError(f"{source}: expected a JSON object, got {type(truth).__name__}")
    holder = truth if "primitives" in truth else truth.get("object")
    if not isinstance(holder, dict) or not isinstance(holder.get("primitives"), list):
        raise ConfigError(
            f"{source}: no 'primitives' list (expected a simulator truth.json: top-level "
            "'primitives', or 'object.primitives' of a stereo scene)"
        )
    prims = holder["primitives"]
    if not prims:
        raise ConfigError(f"{source}: primitives: the list is empty")
    key = "primitives" if holder is truth else "object.primitives"
    built = [primitive_from_truth(p, f"{source}: {key}.{i}") for i, p in enumerate(prims)]
    name = truth.get("object") if isinstance(truth.get("object"), str) else holder.get("name")
    t2w = truth.get("tracker2world")
    return SimObject(
        str(name or "object"),
        built,
        check_transform(t2w) if t2w is not None else np.eye(4),
        ExplorationConfig(),
        NoiseConfig(),
        Path(source) if not source.startswith("<") else None,
    )
