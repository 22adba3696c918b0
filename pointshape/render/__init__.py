"""Offscreen rendering: PNGs of clouds and meshes, and pinhole images with depth.

Open3D's ``OffscreenRenderer`` runs in a child process (:class:`RenderWorker`) that
owns one renderer: a missing Vulkan driver aborts that child, not the caller, and
the renderer is used from the thread that made it. :func:`probe` says whether
rendering works here (cached per process). Renders are deterministic: post-processing,
shadows and antialiasing are off, so the same input gives the same pixels.

Example
-------
>>> from pointshape.render import colors_by_station, render_scene
>>> render_scene("trace.png", clouds=[{"points": pts, "colors": colors_by_station(st),
...                                    "point_size": 5}], view="iso")  # doctest: +SKIP
"""

from pointshape.render._camera import (
    VIEW_NAMES,
    PinholeCamera,
    frame_view,
    intrinsics_from_fov,
    look_at,
    robust_bounds,
    support_axes,
)
from pointshape.render._client import INSTALL_HINT, RenderWorker, probe, reset
from pointshape.render._colors import (
    COLOR_BY,
    INDEX_RGB,
    LABEL_PALETTE,
    OUTLIER_RGB,
    THUMB_RGB,
    colors_by_height,
    colors_by_label,
    colors_by_station,
    colors_for,
    resolve_color_by,
    rgb_unit,
)
from pointshape.render._scene import (
    check_cloud_spec,
    check_mesh_spec,
    render_pinhole,
    render_pinhole_views,
    render_scene,
    render_scenes,
    write_png,
)

__all__ = [
    "COLOR_BY",
    "INDEX_RGB",
    "INSTALL_HINT",
    "LABEL_PALETTE",
    "OUTLIER_RGB",
    "THUMB_RGB",
    "VIEW_NAMES",
    "PinholeCamera",
    "RenderWorker",
    "check_cloud_spec",
    "check_mesh_spec",
    "colors_by_height",
    "colors_by_label",
    "colors_by_station",
    "resolve_color_by",
    "rgb_unit",
    "colors_for",
    "frame_view",
    "intrinsics_from_fov",
    "look_at",
    "probe",
    "render_pinhole",
    "render_pinhole_views",
    "render_scene",
    "render_scenes",
    "reset",
    "robust_bounds",
    "support_axes",
    "write_png",
]
