"""Scenes for the render worker: check what the caller gives, frame it, render it, write PNGs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.camera import check_intrinsics
from pointshape.errors import InputError
from pointshape.render._camera import (
    PinholeCamera,
    camera_from_mapping,
    check_image_size,
    frame_view,
)
from pointshape.render._client import RenderWorker, run_jobs
from pointshape.render._colors import NEUTRAL_RGB, OUTLIER_RGB

_CLOUD_KEYS = {"points", "colors", "point_size"}
_MESH_KEYS = {
    "vertices",
    "triangles",
    "color",
    "vertex_colors",
    "opacity",
    "style",
    "shading",
    "texture",
    "uvs",
    "line_width",
}


def _rgb(value: Any, name: str) -> np.ndarray:
    c = np.asarray(value, dtype=np.float64).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > 1:
        raise InputError(f"{name} must be 3 numbers in [0, 1] (RGB), got {np.asarray(value)}")
    return c


def _colors(value: Any, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1:
        return np.tile(_rgb(arr, name), (n, 1))
    if arr.shape != (n, 3):
        raise InputError(
            f"{name} must have shape ({n}, 3) (one RGB per point) or (3,), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or (n and (arr.min() < 0 or arr.max() > 1)):
        raise InputError(f"{name} must be RGB values in [0, 1]")
    return arr


def _number(value: Any, name: str, lo: float, hi: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not lo <= x <= hi:
        raise InputError(f"{name} must be in [{lo}, {hi}], got {x}")
    return x


def check_cloud_spec(spec: Mapping[str, Any], index: int = 0) -> dict[str, Any]:
    """Check one cloud of a scene: ``{"points": (n, 3), "colors": (n, 3) or (3,), "point_size"}``.

    Returns the worker's form (float64 arrays, defaults filled in).
    """
    from pointshape.cloud import check_points

    where = f"clouds[{index}]"
    if not isinstance(spec, Mapping):
        raise InputError(f"{where} must be a mapping with 'points', got {type(spec).__name__}")
    unknown = set(spec) - _CLOUD_KEYS
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; expected "
            f"{', '.join(sorted(_CLOUD_KEYS))}"
        )
    if "points" not in spec:
        raise InputError(f"{where}: missing 'points' (array of shape (n_points, 3))")
    pts = check_points(spec["points"], min_points=0, name=f"{where}.points")
    colors = _colors(spec.get("colors", NEUTRAL_RGB), len(pts), f"{where}.colors")
    size = _number(spec.get("point_size", 4.0), f"{where}.point_size", 0.5, 64.0)
    return {"type": "points", "points": pts, "colors": colors, "point_size": size}


def check_mesh_spec(spec: Mapping[str, Any] | Sequence[Any], index: int = 0) -> dict[str, Any]:
    """Check one mesh of a scene.

    ``spec`` is a mapping with ``vertices`` (n, 3), ``triangles`` (m, 3) and optionally
    ``color`` (RGB), ``vertex_colors`` (n, 3), ``opacity`` (0..1], ``style``
    ("solid" | "wireframe"), ``shading`` ("lit" | "unlit"), ``texture`` (h, w, 3) uint8
    with ``uvs`` (3 m, 2) (per triangle corner; unlit only), ``line_width`` (px) -- or
    a tuple ``(vertices, triangles, rgb)`` as in ``RunContext.meshes``.
    """
    from pointshape.cloud import check_points

    where = f"meshes[{index}]"
    if isinstance(spec, tuple | list) and len(spec) == 3:
        spec = {"vertices": spec[0], "triangles": spec[1], "color": spec[2]}
    if not isinstance(spec, Mapping):
        raise InputError(
            f"{where} must be a mapping with 'vertices' and 'triangles' or a "
            f"(vertices, triangles, rgb) tuple, got {type(spec).__name__}"
        )
    unknown = set(spec) - _MESH_KEYS
    if unknown:
        raise InputError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; expected "
            f"{', '.join(sorted(_MESH_KEYS))}"
        )
    for key in ("vertices", "triangles"):
        if key not in spec:
            raise InputError(f"{where}: missing {key!r}")
    verts = check_points(spec["vertices"], min_points=0, name=f"{where}.vertices")
    tri = np.asarray(spec["triangles"])
    if tri.ndim != 2 or tri.shape[1] != 3 or (tri.size and tri.dtype.kind not in "iu"):
        raise InputError(
            f"{where}.triangles must be integers of shape (n_triangles, 3), got "
            f"shape {tri.shape} dtype {tri.dtype}"
        )
    tri = tri.astype(np.int32)
    if tri.size and (tri.min() < 0 or tri.max() >= len(verts)):
        raise InputError(
            f"{where}.triangles index vertices 0..{len(verts) - 1}, got {tri.min()}..{tri.max()}"
        )
    style = spec.get("style", "solid")
    if style not in ("solid", "wireframe"):
        raise InputError(f"{where}.style must be 'solid' or 'wireframe', got {style!r}")
    shading = spec.get("shading", "lit")
    if shading not in ("lit", "unlit"):
        raise InputError(f"{where}.shading must be 'lit' or 'unlit', got {shading!r}")
    opacity = _number(spec.get("opacity", 1.0), f"{where}.opacity", 0.0, 1.0)
    if opacity <= 0:
        raise InputError(f"{where}.opacity must be > 0, got {opacity}")
    if opacity < 1 and shading == "unlit":
        raise InputError(f"{where}: transparency (opacity < 1) needs shading 'lit'")
    vc = spec.get("vertex_colors")
    if vc is not None:
        vc = _colors(vc, len(verts), f"{where}.vertex_colors")
    tex, uvs = spec.get("texture"), spec.get("uvs")
    if (tex is None) != (uvs is None):
        raise InputError(f"{where}: 'texture' and 'uvs' go together")
    if tex is not None:
        tex = np.asarray(tex)
        if tex.ndim != 3 or tex.shape[2] != 3 or tex.dtype != np.uint8 or min(tex.shape[:2]) < 1:
            raise InputError(
                f"{where}.texture must be uint8 of shape (h, w, 3), got shape "
                f"{tex.shape} dtype {tex.dtype}"
            )
        uvs = np.asarray(uvs, dtype=np.float64)
        if uvs.shape != (3 * len(tri), 2) or not np.all(np.isfinite(uvs)):
            raise InputError(
                f"{where}.uvs must be finite, shape ({3 * len(tri)}, 2) (one per "
                f"triangle corner), got shape {uvs.shape}"
            )
        if shading != "unlit":
            raise InputError(f"{where}: textures need shading 'unlit'")
    return {
        "type": "mesh",
        "vertices": verts,
        "triangles": tri,
        "color": _rgb(spec.get("color", OUTLIER_RGB), f"{where}.color"),
        "vertex_colors": vc,
        "opacity": opacity,
        "style": style,
        "shading": shading,
        "texture": tex,
        "uvs": uvs,
        "line_width": _number(spec.get("line_width", 1.0), f"{where}.line_width", 0.5, 16.0),
    }


def _geometries(clouds: Sequence[Any], meshes: Sequence[Any]) -> list[dict[str, Any]]:
    if isinstance(clouds, Mapping) or isinstance(meshes, Mapping):
        raise InputError("clouds and meshes must be lists (of mappings)")
    geoms = [check_cloud_spec(c, i) for i, c in enumerate(clouds)]
    geoms += [check_mesh_spec(m, i) for i, m in enumerate(meshes)]
    return geoms


def _framing_points(geoms: list[dict[str, Any]]) -> np.ndarray:
    pts = [g["points"] for g in geoms if g["type"] == "points" and len(g["points"])]
    if not pts:
        pts = [g["vertices"] for g in geoms if g["type"] == "mesh" and len(g["vertices"])]
    if not pts:
        raise InputError("nothing to render: no cloud has points and no mesh has vertices")
    return np.concatenate(pts)


def _camera_job(cam: PinholeCamera) -> dict[str, Any]:
    return {"K": cam.K, "world2camera": cam.world2camera, "near": cam.near, "far": cam.far}


def write_png(path: str | Path, rgb: np.ndarray, compression: int = 6) -> Path:
    """Write an RGB image, shape (h, w, 3) uint8, as PNG, atomically (same pixels -> same bytes)."""
    from pointshape.io.images import encode_image
    from pointshape.io.outdir import atomic_write_bytes

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"render output {path} must end in .png")
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(
            f"Expected an RGB image of shape (h, w, 3) uint8, got shape {rgb.shape} "
            f"dtype {rgb.dtype}"
        )
    return atomic_write_bytes(path, encode_image(rgb[..., ::-1], ".png", compression))


def _scene_job(clouds, meshes, width, height, view, background, fov_deg, fill, trim, axes):
    width, height = check_image_size(width, height)
    geoms = _geometries(clouds, meshes)
    if isinstance(view, PinholeCamera):
        cam = view
    elif isinstance(view, Mapping):
        cam = camera_from_mapping(view, width, height)
    elif isinstance(view, str):
        cam = frame_view(_framing_points(geoms), view, width, height, fov_deg, fill, trim, axes)
    else:
        raise InputError(f"view must be 'iso', 'front', 'top' or a camera mapping, got {view!r}")
    if (cam.width, cam.height) != (width, height):
        raise InputError(f"camera is {cam.width}x{cam.height}, image is {width}x{height}")
    return {
        "width": width,
        "height": height,
        "background": _rgb(background, "background"),
        "depth": False,
        "cameras": [_camera_job(cam)],
        "geometries": geoms,
    }


def render_scene(
    path_png: str | Path | None,
    clouds: Sequence[Mapping[str, Any]] = (),
    meshes: Sequence[Any] = (),
    width: int = 1280,
    height: int = 960,
    view: str | Mapping[str, Any] | PinholeCamera = "iso",
    background: Sequence[float] = (1.0, 1.0, 1.0),
    *,
    fov_deg: float = 30.0,
    fill: float = 0.85,
    trim: float = 0.01,
    axes: np.typing.ArrayLike | None = None,
    worker: RenderWorker | None = None,
) -> np.ndarray:
    """Render clouds and meshes offscreen into a PNG.

    Parameters
    ----------
    path_png : path-like or None
        Where to write the PNG (atomically); ``None`` only returns the image.
    clouds : list of mapping
        Each ``{"points": (n, 3), "colors": (n, 3) or (3,) in [0, 1], "point_size": px}``.
    meshes : list of mapping or tuple
        Each ``{"vertices": (n, 3), "triangles": (m, 3), "color": rgb, "opacity": 0..1,
        "style": "solid" | "wireframe"}`` (see :func:`check_mesh_spec`) or
        ``(vertices, triangles, rgb)``.
    width, height : int
        Image size, pixels.
    view : {"iso", "front", "top"} or mapping or PinholeCamera
        A named view that frames the clouds (:func:`frame_view`), or a camera:
        ``{"eye", "center", "up", "fov_deg"}`` or ``{"K", "world2camera", "near", "far"}``.
    background : rgb
        Background colour in [0, 1] (default white).
    fov_deg, fill : float
        Vertical field of view and frame fill of the named views.
    trim : float
        Fraction of the points, farthest from their median, that the named views leave out
        of the framing (they are still drawn): outliers do not shrink the object.
    axes : array-like, shape (3, 3), optional
        The named views' right, forward and up as world directions (rows; default the
        world's: z up); :func:`~pointshape.render.support_axes` makes them for a scan.
    worker : RenderWorker, optional
        Worker to render on (default: the process-wide one).

    Returns
    -------
    rgb : ndarray, shape (height, width, 3), uint8

    Raises
    ------
    RenderError
        If offscreen rendering is unavailable or fails.
    InputError
        If a cloud, mesh or camera is malformed.
    """
    return render_scenes(
        [
            {
                "path_png": path_png,
                "clouds": clouds,
                "meshes": meshes,
                "width": width,
                "height": height,
                "view": view,
                "background": background,
                "fov_deg": fov_deg,
                "fill": fill,
                "trim": trim,
                "axes": axes,
            }
        ],
        worker=worker,
    )[0]


def render_scenes(
    scenes: Sequence[Mapping[str, Any]], worker: RenderWorker | None = None
) -> list[np.ndarray]:
    """Render several scenes on one worker (one start-up for the batch).

    Parameters
    ----------
    scenes : list of mapping
        Each with the keyword arguments of :func:`render_scene` (``path_png`` first).
    worker : RenderWorker, optional

    Returns
    -------
    images : list of ndarray, shape (height, width, 3), uint8
    """
    allowed = {
        "path_png",
        "clouds",
        "meshes",
        "width",
        "height",
        "view",
        "background",
        "fov_deg",
        "fill",
        "trim",
        "axes",
    }
    jobs, paths = [], []
    for i, sc in enumerate(scenes):
        unknown = set(sc) - allowed
        if unknown:
            raise InputError(f"scenes[{i}]: unknown key(s) {', '.join(sorted(unknown))}")
        jobs.append(
            _scene_job(
                sc.get("clouds", ()),
                sc.get("meshes", ()),
                sc.get("width", 1280),
                sc.get("height", 960),
                sc.get("view", "iso"),
                sc.get("background", (1.0, 1.0, 1.0)),
                sc.get("fov_deg", 30.0),
                sc.get("fill", 0.85),
                sc.get("trim", 0.01),
                sc.get("axes"),
            )
        )
        p = sc.get("path_png")
        if p is not None and Path(p).suffix.lower() != ".png":
            raise InputError(f"scenes[{i}]: render output {p} must end in .png")
        paths.append(p)
    results = run_jobs(jobs, worker)
    images = []
    for p, res in zip(paths, results, strict=True):
        rgb = res[0][0]
        if p is not None:
            write_png(p, rgb)
        images.append(rgb)
    return images


def render_pinhole_views(
    cameras: Sequence[PinholeCamera],
    clouds: Sequence[Any] = (),
    meshes: Sequence[Any] = (),
    background: Sequence[float] = (1.0, 1.0, 1.0),
    depth: bool = True,
    worker: RenderWorker | None = None,
) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Render one scene from several pinhole cameras of the same image size (one upload).

    Returns
    -------
    views : list of (rgb, depth)
        ``rgb`` uint8 (h, w, 3); ``depth`` float32 (h, w), metres along each camera's optical
        axis (``inf`` where nothing was hit), or ``None`` if ``depth`` is false.
    """
    if not cameras:
        raise InputError("render_pinhole_views needs at least one camera")
    sizes = {(c.width, c.height) for c in cameras}
    if len(sizes) != 1:
        raise InputError(f"all cameras of one render must have one image size, got {sizes}")
    ((w, h),) = sizes
    job = {
        "width": w,
        "height": h,
        "background": _rgb(background, "background"),
        "depth": bool(depth),
        "cameras": [_camera_job(c) for c in cameras],
        "geometries": _geometries(clouds, meshes),
    }
    out = run_jobs([job], worker)[0]
    if depth:
        out = [
            (rgb, np.where(d > cam.far * 0.999, np.inf, d).astype(np.float32))
            for (rgb, d), cam in zip(out, cameras, strict=True)
        ]
    return out


def render_pinhole(
    K: np.typing.ArrayLike,
    width: int,
    height: int,
    world2camera: np.typing.ArrayLike,
    scene: Mapping[str, Any],
    background: Sequence[float] = (1.0, 1.0, 1.0),
    near: float = 0.01,
    far: float = 100.0,
    worker: RenderWorker | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Render what a calibrated pinhole camera sees: image and depth.

    Pixel conventions are OpenCV's: the point ``X`` (world) lands at
    ``K (R X + t)`` (dehomogenised) with the centre of the top-left pixel at ``(0, 0)``.

    Parameters
    ----------
    K : array-like, shape (3, 3)
        Intrinsics, pixels (no distortion).
    width, height : int
        Image size, pixels.
    world2camera : array-like, shape (4, 4)
        Extrinsics (camera frame: x right, y down, z forward).
    scene : mapping
        ``{"clouds": [...], "meshes": [...]}`` as in :func:`render_scene`.
    background : rgb
    near, far : float
        Clipping distances, metres.

    Returns
    -------
    rgb : ndarray, shape (height, width, 3), uint8
    depth : ndarray, shape (height, width), float32
        Distance along the optical axis (camera z), metres; ``inf`` where nothing was hit.
    """
    from pointshape.frames import check_transform

    unknown = set(scene) - {"clouds", "meshes"}
    if unknown:
        raise InputError(
            f"scene: unknown key(s) {', '.join(sorted(unknown))}; expected clouds, meshes"
        )
    if not 0.0 < near < far:
        raise InputError(f"clipping needs 0 < near < far, got near={near}, far={far}")
    w, h = check_image_size(width, height)
    cam = PinholeCamera(
        check_intrinsics(K), check_transform(world2camera), w, h, float(near), float(far)
    )
    rgb, depth = render_pinhole_views(
        [cam], scene.get("clouds", ()), scene.get("meshes", ()), background, True, worker
    )[0]
    return rgb, depth
