"""The run context's typed slots: meshes, stereo and tracker-camera state."""

from __future__ import annotations

import numpy as np

from pointshape.cloud import Mesh
from pointshape.pipeline.context import RunContext, StereoState, TrackerCameraState


def _ctx(tmp_path) -> RunContext:
    return RunContext(base_dir=tmp_path, out_dir=tmp_path)


def test_meshes_are_typed_and_bare_tuples_still_unpack(tmp_path):
    ctx = _ctx(tmp_path)
    v, t = np.zeros((3, 3)), np.array([[0, 1, 2]])
    ctx.put_mesh("a", Mesh(v, t, (1.0, 0.0, 0.0)))
    ctx.meshes["b"] = (v, t, (0.0, 1.0, 0.0))  # what a step that predates Mesh stores
    items = ctx.mesh_items()
    assert [name for name, _ in items] == ["a", "b"]
    assert all(isinstance(m, Mesh) for _, m in items)
    assert items[1][1].colour == (0.0, 1.0, 0.0) and items[0][1].triangles.shape == (1, 3)
    vertices, triangles, colour = ctx.meshes["a"]
    assert vertices is v and colour == (1.0, 0.0, 0.0)


def test_each_run_has_its_own_state_slots(tmp_path):
    a, b = _ctx(tmp_path), _ctx(tmp_path)
    assert isinstance(a.stereo, StereoState) and isinstance(a.tracker_camera, TrackerCameraState)
    a.stereo.disparity = np.zeros((2, 2))
    assert b.stereo.disparity is None and a.tracker_camera.inliers is None
