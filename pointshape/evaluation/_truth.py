"""The true shape of a simulated session: its solid, its surface, distances to it.

Built from the simulator's own object definitions (:mod:`pointshape.sim.objects`), never
from the code under test (:mod:`pointshape.fusion`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.errors import ConfigError, DataFormatError
from pointshape.sim.objects import (
    Box,
    Cylinder,
    Frustum,
    Plane,
    Primitive,
    SimObject,
    Sphere,
    TorusSegment,
    object_from_truth,
)

#: Target triangle edge of the true-surface meshes, metres (chordal error ~ edge^2 / 8 r:
#: 3 microns on a 37 mm cylinder).
TRUE_MESH_EDGE_M = 0.001
#: A primitive's face counts as the object's surface where every other primitive's signed
#: distance is above this (coincident faces, e.g. a body's top and a shoulder's bottom, are
#: inside the union and left out).
SEAM_TOLERANCE_M = 1e-5
#: Samples of the true surface per square millimetre (completeness).
SAMPLES_PER_MM2 = 2.0


def _o3d():
    import open3d as o3d

    return o3d


def _frame(axis: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
    """Rotation whose columns are (x, y, axis), right-handed."""
    from pointshape.sim.objects import perpendicular_basis

    a = np.asarray(axis, float) / np.linalg.norm(axis)
    if x is None:
        x, _ = perpendicular_basis(a)
    x = np.asarray(x, float) / np.linalg.norm(x)
    return np.column_stack([x, np.cross(a, x), a])


def _placed(mesh, R: np.ndarray, t: np.ndarray):
    v = np.asarray(mesh.vertices) @ R.T + t
    mesh.vertices = _o3d().utility.Vector3dVector(v)
    return mesh


def _closed_meshes(p: Primitive, edge: float) -> list:
    """Closed Open3D meshes whose union of surfaces contains the primitive solid's boundary."""
    o3d = _o3d()
    TM = o3d.geometry.TriangleMesh
    if isinstance(p, Cylinder | Frustum):
        h2 = p.height / 2.0
        rb, rt = (float(r) for r in p.radius_at(np.array([-h2, h2])))
        rmax = max(rb, rt)
        res = max(48, math.ceil(2 * math.pi * rmax / edge))
        split = max(1, math.ceil(p.height / edge))
        m = TM.create_cylinder(radius=1.0, height=p.height, resolution=res, split=split)
        v = np.asarray(m.vertices)
        r = rb + (rt - rb) * (v[:, 2] / p.height + 0.5)  # a frustum: a cylinder scaled along z
        v[:, :2] *= r[:, None]
        m.vertices = o3d.utility.Vector3dVector(v)
        return [_placed(m, _frame(p.axis), p.center)]
    if isinstance(p, Sphere):
        res = max(24, math.ceil(math.pi * p.radius / edge))
        return [_placed(TM.create_sphere(radius=p.radius, resolution=res), np.eye(3), p.center)]
    if isinstance(p, Box | Plane):
        b = p.as_box() if isinstance(p, Plane) else p
        m = TM.create_box(*b.size)
        m.translate(-b.size / 2.0)
        return [_placed(m, b.rotation, b.center)]
    if isinstance(p, TorusSegment):
        # The solid the simulator's sdf describes: a tube swept along the arc, with a
        # ball at each end. The whole ring and the two balls; the filter keeps the solid's
        # boundary.
        rad = max(48, math.ceil(2 * math.pi * (p.major_radius + p.minor_radius) / edge))
        tub = max(16, math.ceil(2 * math.pi * p.minor_radius / edge))
        ring = TM.create_torus(p.major_radius, p.minor_radius, rad, tub)
        out = [_placed(ring, _frame(p.axis, p.arc_mid), p.center)]
        half = math.radians(p.arc_deg) / 2.0
        res = max(16, math.ceil(math.pi * p.minor_radius / edge))
        for a in (-half, half):
            c = p.center + p.major_radius * p._dir(np.array([a]))[0]
            out.append(_placed(TM.create_sphere(p.minor_radius, res), np.eye(3), c))
        return out
    raise ConfigError(f"no true-surface mesh for primitive type {p.type!r}")


def _concat(meshes: list):
    o3d = _o3d()
    verts, tris, n = [], [], 0
    for m in meshes:
        v, t = np.asarray(m.vertices), np.asarray(m.triangles)
        verts.append(v)
        tris.append(t + n)
        n += len(v)
    out = o3d.geometry.TriangleMesh()
    out.vertices = o3d.utility.Vector3dVector(np.vstack(verts))
    out.triangles = o3d.utility.Vector3iVector(np.vstack(tris).astype(np.int32))
    return out


def surface_mesh(obj: SimObject, edge: float = TRUE_MESH_EDGE_M):
    """The boundary of the union of the object's solids as one triangle mesh (world frame).

    Each primitive's closed mesh (Open3D's cylinder, sphere, box, torus; a frustum is a
    cylinder scaled along its axis) keeps the triangles whose centroid lies on that
    primitive's solid boundary and outside every other primitive's solid (the simulator's
    signed distances). Where two primitives cross, the cut edge is jagged at the scale of
    ``edge``.
    """
    kept = []
    for i, p in enumerate(obj.primitives):
        others = [q for j, q in enumerate(obj.primitives) if j != i]
        for m in _closed_meshes(p, edge):
            v, t = np.asarray(m.vertices), np.asarray(m.triangles)
            c = v[t].mean(axis=1)
            keep = np.abs(p.sdf(c)) < max(20 * SEAM_TOLERANCE_M, 0.02 * edge)
            for q in others:
                keep &= q.sdf(c) > SEAM_TOLERANCE_M
            m.triangles = _o3d().utility.Vector3iVector(t[keep])
            m.remove_unreferenced_vertices()
            kept.append(m)
    mesh = _concat(kept)
    mesh.compute_triangle_normals()
    return mesh


def mesh_area(mesh) -> float:
    return float(mesh.get_surface_area()) if len(mesh.triangles) else 0.0


def sample_mesh(mesh, per_mm2: float, seed: int, max_points: int = 2_000_000) -> np.ndarray:
    """Points uniformly by area on a triangle mesh (Open3D, seeded), shape (n, 3)."""
    o3d = _o3d()
    area = mesh_area(mesh)
    if area <= 0.0:
        return np.empty((0, 3))
    n = int(min(max_points, max(1000, round(area * 1e6 * per_mm2))))
    o3d.utility.random.seed(int(seed))
    return np.asarray(mesh.sample_points_uniformly(number_of_points=n).points)


def mesh_distance(mesh, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (m) of points to a triangle mesh (Open3D RaycastingScene)."""
    o3d = _o3d()
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(points) == 0:
        return np.empty(0)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene.compute_distance(o3d.core.Tensor(points)).numpy().astype(np.float64)


@dataclass
class TrueShape:
    """The truth a reconstruction is scored against.

    Attributes
    ----------
    object : SimObject
        The simulated object (world frame, metres).
    support_z : float
        Height of the support (table top): the object's lowest point.
    mesh : open3d.geometry.TriangleMesh
        The object's whole surface (the union's boundary), bottom included.
    samples : ndarray, shape (n, 3)
        The surface sampled uniformly by area, **without** the face standing on the
        support (what completeness is measured on).
    source : str
    """

    object: SimObject
    support_z: float
    mesh: Any
    samples: np.ndarray
    source: str = "<memory>"
    support_is_solid: bool = True
    _bounds: tuple[np.ndarray, np.ndarray] = field(default=None, repr=False)  # type: ignore[assignment]
    _parts: dict[str, np.ndarray] = field(default=None, repr=False)  # type: ignore[assignment]

    @property
    def sample_parts(self) -> dict[str, np.ndarray]:
        """Masks of :attr:`samples` by the primitive whose surface each lies on (nearest)."""
        if self._parts is None:
            near = np.abs(self.object.distances(self.samples)).argmin(axis=1)
            names = [p.name for p in self.object.primitives]
            self._parts = {n: near == i for i, n in enumerate(names) if np.any(near == i)}
        return self._parts

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box of the object's surface, (min, max)."""
        if self._bounds is None:
            v = np.asarray(self.mesh.vertices)
            self._bounds = (v.min(axis=0), v.max(axis=0))
        return self._bounds

    def inside(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Whether points are inside the true solid: the object, and (when
        ``support_is_solid``) the support below ``support_z`` (the table top)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        solid = self.object.sdf(p) < 0.0
        if self.support_is_solid:
            solid |= p[:, 2] < self.support_z
        return solid

    def distance(self, points: np.typing.ArrayLike) -> np.ndarray:
        """Unsigned distance (m) of points to the object's surface."""
        return mesh_distance(self.mesh, np.asarray(points, dtype=np.float64))


def true_shape(
    obj: SimObject,
    *,
    per_mm2: float = SAMPLES_PER_MM2,
    seed: int = 0,
    support_is_solid: bool = True,
    source: str = "<memory>",
) -> TrueShape:
    """Build the :class:`TrueShape` of a simulated object.

    The support is the plane ``z = min z`` of the object (world z up, as in the
    simulator's scenes); the samples on it (the bottom face) are left out of
    ``samples``.
    """
    mesh = surface_mesh(obj)
    v = np.asarray(mesh.vertices)
    support_z = float(v[:, 2].min())
    samples = sample_mesh(mesh, per_mm2, seed)
    samples = samples[samples[:, 2] > support_z + 1e-4]
    return TrueShape(obj, support_z, mesh, samples, source, support_is_solid)


def load_truth(path: str | Path, **kwargs: Any) -> TrueShape:
    """Read a simulator ``truth.json`` (tactile or stereo scene) into a :class:`TrueShape`.

    Raises
    ------
    DataFormatError
        Missing file, not JSON, or no usable primitives (naming the file).
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError("truth file not found", path=path)
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"not valid JSON: {exc}", path=path) from None
    try:
        obj = object_from_truth(data, str(path))
    except ConfigError as exc:
        raise DataFormatError(str(exc).removeprefix(f"{path}: "), path=path) from None
    return true_shape(obj, source=str(path), **kwargs)
