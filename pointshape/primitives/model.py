"""The :class:`Primitive` record: one retrieved sphere, cylinder or plane.

A primitive carries its geometric fit (centre, radius, axis or normal, height
or extent, standard errors, RMS residual), the paper's covariance-matching
pose (rotation, Euler angles, scale, Förstner distances), the classifier
posterior and the GMM components it was merged from. :meth:`Primitive.to_json`
gives exactly the primitive entry of ``result.json`` (DESIGN.md), plus ``rms``
and, for planes, ``thickness``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from pointshape.errors import InputError

SHAPES = ("sphere", "cylinder", "plane")
ShapeType = Literal["sphere", "cylinder", "plane"]


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [float(x) for x in np.asarray(v, dtype=float).ravel()]


def _num(x: Any) -> float | None:
    """A JSON-safe float: non-finite values (undetermined standard errors) become null."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class Primitive:
    """One geometric primitive, in metres, in the frame of the points it was fitted to.

    Attributes
    ----------
    type : {"sphere", "cylinder", "plane"}
    center : ndarray, shape (3,)
        Sphere centre; midpoint of a cylinder's axis segment; centre of a plane's extent.
    radius : float or None
        Sphere or cylinder radius.
    axis : ndarray, shape (3,), or None
        Cylinder axis, unit vector.
    height : float or None
        Cylinder length along the axis (extent of its points).
    normal : ndarray, shape (3,), or None
        Plane normal, unit vector.
    extent : tuple of float or None
        Plane size ``(w, d)`` along its first and second in-plane axes (``w >= d``).
    thickness : float or None
        Plane: distance between two parallel traced faces (0 for one face).
    frame : ndarray, shape (3, 3)
        Columns are orthonormal axes of the primitive (right-handed): for a cylinder
        ``[e1, e2, axis]``, for a plane ``[e1, e2, normal]`` (e1 along ``extent[0]``),
        identity for a sphere. Used to build meshes.
    rms : float
        RMS of the point-to-surface distances, metres.
    std_errors : dict of str to float
        Standard errors of the parameters from the Jacobian, ``sigma^2 (J^T J)^-1``:
        ``radius``, ``center`` (metres, root of the trace of the centre covariance),
        ``axis_deg`` / ``normal_deg`` (degrees), ``offset`` (plane, metres).
    n_points : int
        Points the primitive was fitted to.
    rotation, euler_zyx, scale : ndarray or None
        Covariance matching (paper IV-B): ``Sigma = (R L) Sigma_ideal (R L)^T``; rotation
        (3, 3), intrinsic z-y'-x'' Euler angles (3,) in radians, diagonal of ``L`` (3,).
    posterior : dict of str to float
        Classifier posterior over ``sphere``, ``cylinder``, ``plane``.
    distances : dict of str to float
        Förstner distances of the covariance to each ideal shape.
    components : list of int
        GMM component ids merged into this primitive.
    notes : list of str
        Remarks on the result, e.g. why ``type`` and the most probable ``posterior`` class
        differ (in ``result.json`` only when not empty).
    """

    type: ShapeType
    center: np.ndarray
    radius: float | None = None
    axis: np.ndarray | None = None
    height: float | None = None
    normal: np.ndarray | None = None
    extent: tuple[float, float] | None = None
    thickness: float | None = None
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))
    rms: float = float("nan")
    std_errors: dict[str, float] = field(default_factory=dict)
    n_points: int = 0
    rotation: np.ndarray | None = None
    euler_zyx: np.ndarray | None = None
    scale: np.ndarray | None = None
    posterior: dict[str, float] = field(default_factory=dict)
    distances: dict[str, float] = field(default_factory=dict)
    components: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.type not in SHAPES:
            raise InputError(
                f"Primitive type must be one of {', '.join(SHAPES)}, got {self.type!r}"
            )

    def residuals(self, points: np.typing.ArrayLike, bounded: bool = True) -> np.ndarray:
        """Distances of ``points``, shape (n_points, 3), to the primitive's surface.

        Parameters
        ----------
        points : array-like, shape (n_points, 3)
        bounded : bool
            ``True``: distance to the bounded surface: a cylinder is an open tube of its
            ``height``, a plane the rectangle of its ``extent``, or, when it has two faces
            (``thickness > 0``), the surface of the box ``extent x thickness`` (so the points
            on a traced board's rim lie on it too). ``False``: the unbounded surface.

        Returns
        -------
        residuals : ndarray, shape (n_points,)
            Signed: positive outside the sphere, cylinder or box; for a one-faced plane, the
            sign of the side along ``normal``.
        """
        x = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.center
        if self.type == "sphere":
            return np.linalg.norm(x, axis=1) - self.radius
        if self.type == "cylinder":
            t = x @ self.axis
            radial = np.linalg.norm(x - t[:, None] * self.axis, axis=1) - self.radius
            if not bounded or self.height is None:
                return radial
            beyond = np.maximum(np.abs(t) - 0.5 * self.height, 0.0)
            return np.where(beyond > 0, np.sqrt(radial * radial + beyond * beyond), radial)
        d = x @ self.normal
        half_t = 0.5 * float(self.thickness or 0.0)
        if not bounded or self.extent is None:
            return np.abs(d) - half_t if half_t else d
        local = np.abs(x @ self.frame)  # (u, v, w): frame columns are e1, e2, normal
        q = local - np.array([0.5 * self.extent[0], 0.5 * self.extent[1], half_t])
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        sdf = outside + inside
        if half_t:
            return sdf
        return np.where(d < 0, -sdf, sdf)

    def to_json(self) -> dict[str, Any]:
        """The ``result.json`` entry (DESIGN.md): lists and floats only, metres and radians."""
        out: dict[str, Any] = {"type": self.type, "center": _vec(self.center)}
        if self.type == "cylinder":
            out.update(axis=_vec(self.axis), radius=_num(self.radius), height=_num(self.height))
        elif self.type == "sphere":
            out.update(radius=_num(self.radius))
        else:
            out.update(
                normal=_vec(self.normal),
                extent=None if self.extent is None else [float(e) for e in self.extent],
                thickness=_num(self.thickness or 0.0),
            )
        out.update(
            rotation=None if self.rotation is None else np.asarray(self.rotation).tolist(),
            euler_zyx=_vec(self.euler_zyx),
            scale=_vec(self.scale),
            posterior={k: _num(v) for k, v in self.posterior.items()},
            distances={k: _num(v) for k, v in self.distances.items()},
            n_points=int(self.n_points),
            std_errors={k: _num(v) for k, v in self.std_errors.items()},
            components=[int(c) for c in self.components],
            rms=_num(self.rms),
        )
        if self.notes:
            out["notes"] = [str(n) for n in self.notes]
        return out
