"""The stereo simulator draws every primitive an object file allows: the rendered depth at
each primitive's pixels matches the analytic depth (sphere tracing of the simulator's own
signed distance), and every drawn mesh lies on its primitive's surface."""

from __future__ import annotations

import json

import numpy as np
import yaml

from pointshape.sim import stereo as S
from pointshape.sim.objects import load_object, object_from_mapping

#: Tolerances, in one place: faceting of the render meshes (sagitta of 96 segments on a
#: 35 mm sphere: 0.08 mm) and the depth buffer.
MEDIAN_DEPTH_TOL_M = 2e-4
P95_DEPTH_TOL_M = 1e-3
ON_SURFACE_TOL_M = 1e-9  # mesh vertices are points of the surface

ALL_TYPES = {
    "name": "all_primitives",
    "primitives": [
        {
            "type": "cylinder",
            "name": "cyl",
            "center": [0.20, 0.0, 0.04],
            "radius": 0.03,
            "height": 0.08,
        },
        {
            "type": "frustum",
            "name": "cone",
            "center": [0.30, 0.0, 0.03],
            "radius_bottom": 0.03,
            "radius_top": 0.015,
            "height": 0.06,
        },
        {"type": "sphere", "name": "ball", "center": [0.40, 0.0, 0.035], "radius": 0.035},
        {
            "type": "box",
            "name": "brick",
            "center": [0.50, 0.0, 0.035],
            "size": [0.06, 0.05, 0.07],
            "euler_zyx_deg": [30.0, 0.0, 0.0],
        },
        {
            "type": "torus",
            "name": "ring",
            "center": [0.62, 0.0, 0.06],
            "axis": [0.0, 1.0, 0.0],
            "arc_mid": [0.0, 0.0, 1.0],
            "major_radius": 0.035,
            "minor_radius": 0.008,
            "arc_deg": 270.0,
            "arc_margin_deg": 20.0,
        },
        {
            "type": "plane",
            "name": "board",
            "center": [0.40, 0.10, 0.17],
            "normal": [0, -1, 0],
            "axis_u": [1.0, 0.0, 0.0],
            "extent": [0.45, 0.06],
            "thickness": 0.01,
        },
    ],
}


def test_every_type_gets_textured_meshes_on_its_surface():
    obj = object_from_mapping(ALL_TYPES)
    for p in obj.primitives:
        one = object_from_mapping(
            {**ALL_TYPES, "primitives": [q for q in ALL_TYPES["primitives"] if q["name"] == p.name]}
        )
        meshes = S.object_meshes(one, 0.006, np.random.default_rng(0))
        assert meshes, p.type
        for m in meshes:
            assert m["texture"].dtype == np.uint8 and m["texture"].std() > 5, p.type
            assert m["uvs"].shape == (3 * len(m["triangles"]), 2)
            assert m["triangles"].max() < len(m["vertices"])
        v = np.vstack([m["vertices"] for m in meshes])
        sdf = one.sdf(v)
        assert sdf.max() < ON_SURFACE_TOL_M, p.type  # nothing drawn outside the solid
        # all on the surface (a handle's end balls: their inner halves lie inside the tube)
        assert np.median(np.abs(sdf)) < ON_SURFACE_TOL_M, p.type


def test_lids_inside_the_object_are_not_drawn():
    bottle = load_object("configs/objects/wine_bottle.yaml")
    meshes = S.object_meshes(bottle, 0.006, np.random.default_rng(0))
    discs = [m for m in meshes if np.ptp(m["vertices"][:, 2]) < 1e-12]
    heights = sorted(round(float(m["vertices"][0, 2]), 6) for m in discs)
    assert heights == [0.0, 0.34]  # the bottom and the neck's top, not the inner joints


def _analytic_depth(obj, K, cam2world, w, h):
    """Depth along the optical axis of the first hit of each pixel's ray with the object
    (sphere tracing its exact signed distance) or the table z = 0; and what was hit."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d = d_cam.reshape(-1, 3) @ cam2world[:3, :3].T  # depth t along d_cam is the camera z
    o = cam2world[:3, 3]
    norm = np.linalg.norm(d, axis=1)
    t = np.full(len(d), 0.3)
    active = np.arange(len(d))
    for _ in range(300):
        s = obj.sdf(o + t[active, None] * d[active])
        t[active] = np.minimum(t[active] + np.maximum(s, 0.0) / norm[active], 5.0)
        active = active[(s > 1e-7) & (t[active] < 5.0)]
        if not active.size:
            break
    hit = obj.sdf(o + t[:, None] * d) < 1e-5
    t_table = np.where(d[:, 2] < 0, -o[2] / np.minimum(d[:, 2], -1e-12), np.inf)
    t_obj = np.where(hit, t, np.inf)
    depth = np.minimum(t_obj, t_table)
    which = np.where(
        t_obj < t_table,
        obj.distances(o + np.where(np.isfinite(depth), depth, 0.0)[:, None] * d).argmin(axis=1),
        -1,
    )
    return depth.reshape(h, w), which.reshape(h, w)


def test_rendered_depth_of_every_primitive_is_analytic(renderer, tmp_path):
    import cv2

    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "all.yaml").write_text(yaml.safe_dump(ALL_TYPES))
    scene = {
        "name": "all_primitives",
        "object": "all.yaml",
        "rig": {"image_size": [320, 240], "fx": 400.0},
        "wall": None,
        "pairs": [{"name": "pair", "depth": True}],
        "calibration": None,
        "png_compression": 1,
    }
    (tmp_path / "cfg" / "scene.yaml").write_text(yaml.safe_dump(scene))
    S.simulate_stereo(tmp_path / "cfg" / "scene.yaml", tmp_path / "out")
    rig = json.loads((tmp_path / "out/pair/rig.json").read_text())
    depth = np.load(tmp_path / "out/pair/depth.npy").astype(np.float64)
    obj = object_from_mapping(ALL_TYPES)
    K, c2w = np.array(rig["K_left"]), np.array(rig["camera_left2world"])
    truth, which = _analytic_depth(obj, K, c2w, 320, 240)
    for i, p in enumerate(obj.primitives):
        mask = cv2.erode((which == i).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        assert mask.sum() > 40, f"{p.type} barely visible: {mask.sum()} px"
        err = np.abs(depth[mask] - truth[mask])
        assert np.median(err) < MEDIAN_DEPTH_TOL_M, (p.type, np.median(err))
        assert np.percentile(err, 95) < P95_DEPTH_TOL_M, (p.type, np.percentile(err, 95))
    # and the object is drawn where it is, not elsewhere: pixels that see nothing of it
    table = cv2.erode((which == -1).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    table &= np.isfinite(truth) & np.isfinite(depth)  # the rendered table ends, the plane does not
    assert table.mean() > 0.3
    assert np.median(np.abs(depth[table] - truth[table])) < MEDIAN_DEPTH_TOL_M
