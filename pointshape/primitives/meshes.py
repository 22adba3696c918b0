"""Triangle meshes of primitives, and their export to PLY and OBJ.

Meshes are built with Open3D's generators (``TriangleMesh.create_sphere``,
``create_cylinder`` (with caps), ``create_box``) in the primitive's own frame and
moved into place; a plane is a box: its two traced faces' slab, or, for one face, a
thin box (0.2 % of its larger side). The
library form is plain arrays, ``(vertices (n, 3) float64, triangles (m, 3) int32)``;
:func:`to_open3d` and :func:`write_mesh` convert and write by suffix.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from pointshape.errors import DataFormatError, InputError
from pointshape.primitives.model import Primitive

MESH_SUFFIXES = (".ply", ".obj")

#: Colours of primitive types in renders and exports (RGB in 0..1).
TYPE_COLORS: dict[str, tuple[float, float, float]] = {
    "sphere": (0.90, 0.45, 0.10),
    "cylinder": (0.15, 0.55, 0.85),
    "plane": (0.30, 0.70, 0.30),
}


def _o3d():
    import open3d as o3d  # lazily: Open3D is slow to import

    return o3d


def _positive(value: float | None, what: str, prim: Primitive) -> float:
    if value is None or not np.isfinite(value) or value <= 0:
        raise InputError(
            f"cannot mesh a {prim.type}: {what} must be a positive number, got {value!r}"
        )
    return float(value)


def primitive_mesh(prim: Primitive, resolution: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a primitive.

    Parameters
    ----------
    prim : Primitive
        A sphere (``center``, ``radius``), a cylinder (``center``, ``radius``, ``height``,
        ``frame``), or a plane (``center``, ``extent``, ``thickness``, ``frame``).
    resolution : int
        Segments around a sphere or cylinder (at least 3).

    Returns
    -------
    vertices : ndarray of float64, shape (n_vertices, 3)
    triangles : ndarray of int32, shape (n_triangles, 3)
        Counter-clockwise seen from outside.

    Raises
    ------
    InputError
        Missing or non-positive sizes, bad resolution.
    """
    if not isinstance(resolution, int | np.integer) or resolution < 3:
        raise InputError(f"resolution must be an integer >= 3, got {resolution!r}")
    o3d = _o3d()
    center = np.asarray(prim.center, dtype=np.float64).reshape(3)
    frame = np.asarray(prim.frame, dtype=np.float64).reshape(3, 3)
    if prim.type == "sphere":
        mesh = o3d.geometry.TriangleMesh.create_sphere(
            radius=_positive(prim.radius, "radius", prim), resolution=max(resolution // 2, 2)
        )
        verts = np.asarray(mesh.vertices) + center
        return verts, np.asarray(mesh.triangles, dtype=np.int32).reshape(-1, 3)
    if prim.type == "cylinder":
        mesh = o3d.geometry.TriangleMesh.create_cylinder(
            radius=_positive(prim.radius, "radius", prim),
            height=_positive(prim.height, "height", prim),
            resolution=resolution,
            split=1,
        )
        local, tris = (
            np.asarray(mesh.vertices),
            np.asarray(mesh.triangles, dtype=np.int32).reshape(-1, 3),
        )
    else:
        if prim.extent is None:
            raise InputError("cannot mesh a plane without an extent")
        w = _positive(prim.extent[0], "extent[0]", prim)
        d = _positive(prim.extent[1], "extent[1]", prim)
        # A box: the traced slab, or a thin one for a one-faced plane (a flat quad would
        # need both windings, which z-fight in renders).
        t = float(prim.thickness or 0.0) or max(2e-3 * max(w, d), 1e-5)
        mesh = o3d.geometry.TriangleMesh.create_box(w, d, t)  # corner at the origin
        local = np.asarray(mesh.vertices) - [w / 2, d / 2, t / 2]
        tris = np.asarray(mesh.triangles, dtype=np.int32).reshape(-1, 3)
    return local @ frame.T + center, tris


def to_open3d(
    vertices: np.typing.ArrayLike,
    triangles: np.typing.ArrayLike,
    color: tuple[float, float, float] | None = None,
    vertex_colors: np.typing.ArrayLike | None = None,
):
    """Legacy ``open3d.geometry.TriangleMesh`` from arrays, with vertex normals and colours.

    Parameters
    ----------
    vertices : array-like, shape (n_vertices, 3)
    triangles : array-like of int, shape (n_triangles, 3)
    color : tuple of 3 floats, optional
        One RGB colour (0..1) for the whole mesh.
    vertex_colors : array-like, shape (n_vertices, 3), optional
        RGB per vertex (0..1); overrides ``color``.
    """
    o3d = _o3d()
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"Expected vertices of shape (n, 3), got shape {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= len(v))):
        raise InputError(
            f"Expected triangles of shape (m, 3) indexing {len(v)} vertices, got shape {t.shape}"
        )
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(t.astype(np.int32))
    )
    mesh.compute_vertex_normals()
    if vertex_colors is not None:
        vc = np.asarray(vertex_colors, dtype=np.float64)
        if vc.shape != v.shape:
            raise InputError(f"Expected vertex_colors of shape {v.shape}, got shape {vc.shape}")
        mesh.vertex_colors = o3d.utility.Vector3dVector(np.clip(vc, 0.0, 1.0))
    elif color is not None:
        mesh.paint_uniform_color(np.asarray(color, dtype=np.float64))
    return mesh


def write_mesh(
    path: str | Path,
    vertices: np.typing.ArrayLike,
    triangles: np.typing.ArrayLike,
    color: tuple[float, float, float] | None = None,
    vertex_colors: np.typing.ArrayLike | None = None,
) -> Path:
    """Write a triangle mesh to PLY (binary) or OBJ by suffix, atomically.

    Colours (``color`` or ``vertex_colors``, see :func:`to_open3d`) are written as vertex
    colours (OBJ: ``v x y z r g b``).

    Raises
    ------
    DataFormatError
        Unknown suffix, or Open3D could not write.
    """
    o3d = _o3d()
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise DataFormatError(
            f"cannot write a mesh as {suffix!r}: expected one of {', '.join(MESH_SUFFIXES)}",
            path=path,
        )
    mesh = to_open3d(vertices, triangles, color, vertex_colors)
    mesh.triangle_normals = o3d.utility.Vector3dVector()  # OBJ cannot hold them; PLY need not
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written under its final name in a private folder beside it, then renamed into place.
    tmp_dir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        tmp = tmp_dir / path.name
        ok = o3d.io.write_triangle_mesh(
            str(tmp),
            mesh,
            write_ascii=False,
            write_vertex_colors=mesh.has_vertex_colors(),
            print_progress=False,
        )
        if not ok or not tmp.is_file():
            raise DataFormatError("Open3D could not write the mesh", path=path)
        os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return path


def read_mesh(path: str | Path, allow_empty: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Read a PLY/OBJ triangle mesh back into ``(vertices, triangles)`` arrays.

    ``allow_empty`` accepts a mesh with no vertices (an empty occupancy map's mesh is written
    as a valid empty file); otherwise it is a :class:`DataFormatError`.
    """
    o3d = _o3d()
    path = Path(path)
    if not path.is_file():
        raise DataFormatError("file not found", path=path)
    mesh = o3d.io.read_triangle_mesh(str(path))
    if len(mesh.vertices) == 0 and not allow_empty:
        raise DataFormatError("no vertices could be read", path=path)
    return np.asarray(mesh.vertices).reshape(-1, 3), np.asarray(
        mesh.triangles, dtype=np.int32
    ).reshape(-1, 3)
