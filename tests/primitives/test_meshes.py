"""Primitive meshes: geometry on the surface, closed meshes, PLY/OBJ round trips, errors."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import DataFormatError, InputError
from pointshape.primitives.meshes import primitive_mesh, read_mesh, to_open3d, write_mesh
from pointshape.primitives.model import Primitive

TOL = 1e-9


def _frame(axis):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    e1 = np.cross([0.0, 1.0, 0.0], a)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(a, e1), a])


SPHERE = Primitive(type="sphere", center=np.array([0.1, 0.2, 0.3]), radius=0.05)
CYLINDER = Primitive(
    type="cylinder",
    center=np.array([0.4, 0.0, 0.1]),
    axis=_frame([0.3, 0.0, 1.0])[:, 2],
    radius=0.03,
    height=0.12,
    frame=_frame([0.3, 0.0, 1.0]),
)
BOARD = Primitive(
    type="plane",
    center=np.array([0.0, 0.0, 0.1]),
    normal=np.array([0, 0, 1.0]),
    extent=(0.3, 0.2),
    thickness=0.015,
    frame=np.eye(3),
)
FACE = Primitive(
    type="plane",
    center=np.zeros(3),
    normal=np.array([0, 0, 1.0]),
    extent=(0.3, 0.2),
    thickness=0.0,
    frame=np.eye(3),
)


@pytest.mark.parametrize("prim", [SPHERE, CYLINDER, BOARD, FACE], ids=lambda p: p.type)
def test_mesh_shapes_and_indices(prim):
    v, t = primitive_mesh(prim, resolution=24)
    assert v.ndim == 2 and v.shape[1] == 3 and v.dtype == np.float64
    assert t.ndim == 2 and t.shape[1] == 3 and t.dtype == np.int32
    assert t.min() >= 0 and t.max() < len(v)


def test_sphere_vertices_on_the_sphere():
    v, _ = primitive_mesh(SPHERE)
    np.testing.assert_allclose(np.linalg.norm(v - SPHERE.center, axis=1), 0.05, atol=TOL)


def test_cylinder_vertices_on_side_and_caps():
    v, _ = primitive_mesh(CYLINDER, resolution=32)
    y = v - CYLINDER.center
    t = y @ CYLINDER.axis
    radial = np.linalg.norm(y - t[:, None] * CYLINDER.axis, axis=1)
    assert np.all(np.abs(t) <= 0.06 + TOL)
    side = radial > 1e-6
    np.testing.assert_allclose(radial[side], 0.03, atol=TOL)
    np.testing.assert_allclose(np.abs(t[~side]), 0.06, atol=TOL)  # the two cap centres
    assert (~side).sum() == 2


def test_plane_box_has_the_extent_and_thickness():
    v, t = primitive_mesh(BOARD)
    assert len(v) == 8 and len(t) == 12
    np.testing.assert_allclose(np.ptp(v, axis=0), [0.3, 0.2, 0.015], atol=TOL)
    np.testing.assert_allclose(v.mean(axis=0), BOARD.center, atol=TOL)
    thin, _ = primitive_mesh(FACE)
    assert np.ptp(thin[:, 2]) == pytest.approx(2e-3 * 0.3)


@pytest.mark.parametrize("prim", [SPHERE, CYLINDER, BOARD], ids=lambda p: p.type)
def test_meshes_are_closed(prim):
    v, t = primitive_mesh(prim)
    assert to_open3d(v, t).is_watertight()


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_write_read_round_trip(tmp_path, suffix):
    v, t = primitive_mesh(CYLINDER)
    path = write_mesh(tmp_path / f"cyl{suffix}", v, t, color=(0.1, 0.5, 0.9))
    assert path.is_file() and path.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"cyl{suffix}"]  # no leftovers
    v2, t2 = read_mesh(path)
    assert len(t2) == len(t)
    np.testing.assert_allclose(np.sort(v2, axis=0), np.sort(v, axis=0), atol=1e-6)


def test_vertex_colours_are_written(tmp_path):
    import open3d as o3d

    v, t = primitive_mesh(SPHERE, resolution=8)
    rgb = np.tile([1.0, 0.0, 0.0], (len(v), 1))
    write_mesh(tmp_path / "s.ply", v, t, vertex_colors=rgb)
    mesh = o3d.io.read_triangle_mesh(str(tmp_path / "s.ply"))
    np.testing.assert_allclose(np.asarray(mesh.vertex_colors), rgb, atol=1 / 255)


def test_bad_input(tmp_path):
    v, t = primitive_mesh(SPHERE, resolution=8)
    with pytest.raises(DataFormatError, match="expected one of .ply, .obj"):
        write_mesh(tmp_path / "s.stl", v, t)
    with pytest.raises(InputError, match="radius must be a positive number"):
        primitive_mesh(Primitive(type="sphere", center=np.zeros(3), radius=-1.0))
    with pytest.raises(InputError, match="height"):
        primitive_mesh(
            Primitive(type="cylinder", center=np.zeros(3), radius=0.01, axis=np.array([0, 0, 1.0]))
        )
    with pytest.raises(InputError, match="extent"):
        primitive_mesh(Primitive(type="plane", center=np.zeros(3), normal=np.array([0, 0, 1.0])))
    with pytest.raises(InputError, match="resolution"):
        primitive_mesh(SPHERE, resolution=2)
    with pytest.raises(InputError, match="indexing"):
        to_open3d(v, t + len(v))
    with pytest.raises(InputError, match="vertex_colors"):
        to_open3d(v, t, vertex_colors=np.zeros((3, 3)))
    with pytest.raises(DataFormatError, match="file not found"):
        read_mesh(tmp_path / "missing.ply")
    with pytest.raises(InputError, match="Primitive type"):
        Primitive(type="cone", center=np.zeros(3))
