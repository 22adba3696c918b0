"""The render worker: a child process that owns one Open3D ``OffscreenRenderer``.

Run as ``python -m pointshape.render._worker`` by :class:`pointshape.render.RenderWorker`;
not meant to be imported by users. Open3D's renderer must be used from the thread that
made it, and a missing Vulkan driver aborts the whole process (Filament panics), so it
lives here, away from the caller.

Protocol: length-prefixed pickles (8-byte little-endian size, then the pickle) on
stdin (requests) and on the original stdout (replies); everything Open3D or Filament
prints goes to stderr. On start the worker renders a tiny probe scene and replies
``("ready", info)`` if the image shows it, ``("error", reason)`` otherwise. Then:

- ``("render", job)`` -> ``("ok", [(rgb, depth or None), ...])`` (one per camera) or
  ``("error", message)``;
- ``("close", None)`` or end of input -> exit.

``job`` is built by :mod:`pointshape.render._scene`: ``width``, ``height``,
``background`` (3,), ``depth`` (bool), ``cameras`` (list of dicts with ``K``,
``world2camera``, ``near``, ``far``) and ``geometries`` (dicts with ``type`` "points"
or "mesh"; see ``_scene``).

The environment variable ``POINTSHAPE_RENDER_FAIL`` simulates a broken renderer for
tests: ``abort`` (the child aborts before making the renderer, as with a missing
driver), ``exit`` (exits with status 3), ``blank`` (the probe image comes back empty).
"""

from __future__ import annotations

import os
import sys
from typing import Any

from pointshape.render._protocol import FAIL_ENV, recv, send

#: Sun intensity (lux) of the head light of lit meshes: a surface facing the camera then
#: shows about its own colour (measured with Open3D 0.20 / Filament, post-processing off).
_HEADLIGHT_LUX = 450_000.0


def _srgb_encode(c):
    """Linear [0, 1] -> sRGB-encoded [0, 1] (Filament decodes material colours and textures)."""
    import numpy as np

    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


class _Renderer:
    """One OffscreenRenderer, remade only when the image size changes."""

    def __init__(self) -> None:
        import numpy as np
        import open3d as o3d

        self.np = np
        self.o3d = o3d
        self.rendering = o3d.visualization.rendering
        self.renderer = None
        self.size: tuple[int, int] | None = None

    def _ensure(self, width: int, height: int) -> None:
        if self.size == (width, height):
            return
        self.renderer = None  # free the old one first
        self.renderer = self.rendering.OffscreenRenderer(width, height)
        view = self.renderer.scene.view
        view.set_post_processing(False)  # no tone mapping, no dithering: exact, repeatable
        view.set_shadowing(False)
        view.set_ambient_occlusion(False)
        view.set_antialiasing(False)
        self.size = (width, height)

    # --- geometry -------------------------------------------------------------------------

    def _points(self, g: dict):
        o3d, r = self.o3d, self.rendering
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(g["points"]))
        pcd.colors = o3d.utility.Vector3dVector(g["colors"])
        mat = r.MaterialRecord()
        mat.shader = "defaultUnlit"
        mat.point_size = float(g["point_size"])
        return pcd, mat

    def _mesh(self, g: dict):
        np, o3d, r = self.np, self.o3d, self.rendering
        mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(g["vertices"]), o3d.utility.Vector3iVector(g["triangles"])
        )
        mat = r.MaterialRecord()
        n = len(g["vertices"])
        if g["style"] == "wireframe":
            lines = o3d.geometry.LineSet.create_from_triangle_mesh(mesh)
            lines.colors = o3d.utility.Vector3dVector(np.tile(g["color"], (len(lines.lines), 1)))
            mat.shader = "unlitLine"
            mat.line_width = float(g["line_width"])
            return lines, mat, False
        if g["shading"] == "unlit":
            # Vertex colours reach the image unchanged (material colours are sRGB-decoded
            # and textures too, so textures are encoded first).
            vc = (
                g["vertex_colors"]
                if g["vertex_colors"] is not None
                else np.tile(g["color"], (n, 1))
            )
            mesh.vertex_colors = o3d.utility.Vector3dVector(vc)
            mat.shader = "defaultUnlit"
            # Without UVs Open3D leaves that vertex attribute undefined, and lavapipe then
            # takes tens of seconds (or hangs) on some meshes: give every corner (0, 0).
            mesh.triangle_uvs = o3d.utility.Vector2dVector(np.zeros((3 * len(g["triangles"]), 2)))
            if g["texture"] is not None:
                mesh.vertex_colors = o3d.utility.Vector3dVector(np.ones((n, 3)))
                mesh.triangle_uvs = o3d.utility.Vector2dVector(g["uvs"])
                lut = np.round(_srgb_encode(np.arange(256) / 255.0) * 255.0).astype(np.uint8)
                tex = lut[g["texture"]]
                mat.albedo_img = o3d.geometry.Image(np.ascontiguousarray(tex))
            return mesh, mat, False
        mesh.compute_vertex_normals()
        mesh.vertex_colors = o3d.utility.Vector3dVector(np.ones((n, 3)))
        mesh.triangle_uvs = o3d.utility.Vector2dVector(np.zeros((3 * len(g["triangles"]), 2)))
        color = list(_srgb_encode(g["color"])) + [float(g["opacity"])]
        mat.base_color = color
        mat.base_roughness = 1.0
        mat.base_reflectance = 0.0
        if g["opacity"] < 1.0:
            mat.shader = "defaultLitTransparency"
            mat.has_alpha = True
        else:
            mat.shader = "defaultLit"
        return mesh, mat, True

    # --- render ---------------------------------------------------------------------------

    def render(self, job: dict) -> list[tuple[Any, Any]]:
        np = self.np
        self._ensure(int(job["width"]), int(job["height"]))
        ren = self.renderer
        scene = ren.scene
        scene.clear_geometry()
        bg = [float(c) for c in _srgb_encode(job["background"])] + [1.0]  # decoded again
        scene.set_background(bg)
        lit = False
        for i, g in enumerate(job["geometries"]):
            if g["type"] == "points":
                geom, mat = self._points(g)
            else:
                geom, mat, is_lit = self._mesh(g)
                lit = lit or is_lit
            scene.add_geometry(f"g{i}", geom, mat)
        scene.scene.enable_indirect_light(False)
        scene.scene.enable_sun_light(lit)
        out = []
        w, h = self.size
        for cam in job["cameras"]:
            # Filament samples pixel (i, j) at (i + 0.5, j + 0.5) of K's plane; OpenCV at
            # (i, j). Shifting the principal point by half a pixel makes the image OpenCV's.
            K = np.array(cam["K"], dtype=np.float64)
            K[0, 2] += 0.5
            K[1, 2] += 0.5
            E = np.array(cam["world2camera"], dtype=np.float64)
            ren.setup_camera(K, E, w, h)
            scene.camera.set_projection(K, float(cam["near"]), float(cam["far"]), w, h)
            if lit:
                forward = E[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # head light
                scene.scene.set_sun_light(forward.tolist(), [1.0, 1.0, 1.0], _HEADLIGHT_LUX)
            rgb = np.array(ren.render_to_image(), dtype=np.uint8, copy=True)
            depth = None
            if job["depth"]:
                depth = np.array(
                    ren.render_to_depth_image(z_in_view_space=True), dtype=np.float32, copy=True
                )
            out.append((rgb[..., :3], depth))
        scene.clear_geometry()
        return out

    def probe(self) -> str:
        """Render one red point on white; return "" if it shows, else what went wrong."""
        np = self.np
        job = {
            "width": 16,
            "height": 16,
            "background": (1.0, 1.0, 1.0),
            "depth": False,
            "cameras": [
                {
                    "K": [[16.0, 0, 7.5], [0, 16.0, 7.5], [0, 0, 1]],
                    "world2camera": np.eye(4),
                    "near": 0.1,
                    "far": 10.0,
                }
            ],
            "geometries": [
                {
                    "type": "points",
                    "points": np.array([[0.0, 0.0, 1.0]]),
                    "colors": np.array([[1.0, 0.0, 0.0]]),
                    "point_size": 5.0,
                }
            ],
        }
        rgb = self.render(job)[0][0]
        if os.environ.get(FAIL_ENV) == "blank":
            rgb = np.full_like(rgb, 255)
        if rgb.shape != (16, 16, 3):
            return f"probe image has shape {rgb.shape}, expected (16, 16, 3)"
        centre = rgb[6:10, 6:10].reshape(-1, 3)
        if not np.any((centre[:, 0] > 200) & (centre[:, 1] < 60)):
            return "probe image came back without the probe point (blank render)"
        if not np.all(rgb[0, 0] == 255):
            return f"probe background is {rgb[0, 0].tolist()}, expected white"
        return ""


def main() -> int:
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # whatever Open3D / Filament prints goes to stderr, not into the replies
    sys.stdout = sys.stderr
    requests = sys.stdin.buffer
    fail = os.environ.get(FAIL_ENV, "")
    if fail == "abort":
        os.abort()
    if fail == "exit":
        os._exit(3)
    try:
        import open3d as o3d

        renderer = _Renderer()
        problem = renderer.probe()
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        send(replies, ("error", f"probe failed: {type(exc).__name__}: {exc}"))
        return 1
    if problem:
        send(replies, ("error", problem))
        return 1
    send(replies, ("ready", {"open3d": o3d.__version__, "pid": os.getpid()}))
    while True:
        msg = recv(requests)
        if msg is None or msg[0] == "close":
            return 0
        kind, job = msg
        if kind != "render":
            send(replies, ("error", f"unknown request {kind!r}"))
            continue
        try:
            send(replies, ("ok", renderer.render(job)))
        except Exception as exc:  # noqa: BLE001 - reported to the parent
            send(replies, ("error", f"{type(exc).__name__}: {exc}"))


if __name__ == "__main__":
    sys.exit(main())
