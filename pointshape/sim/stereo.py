"""Stereo simulator: a calibrated virtual stereo head rendering textured scenes with truth.

Why one file of ~1,050 lines: the scene config, its meshes and the two sessions it renders
share :class:`SceneConfig`; the object drawing here is being extended on another branch, so
the split (scene config and meshes into modules of their own) waits for that merge.

A rig like the paper's robotic head (two 640x480 Guppy-like cameras, 10 cm apart,
vergence) renders, through :mod:`pointshape.render` (Open3D's offscreen renderer):

(a) an object from ``configs/objects`` (the wine bottle) on a table before a wall, all
    with procedural high-frequency textures so that block matching has something to
    match: left/right PNG, ground-truth depth (``depth.npy``, metres along the left
    optical axis), ground-truth disparity (``disparity.npy``, pixels; parallel rig only,
    where the images are already rectified: ``d = fx B / Z``), and for a verged pair the
    mask of the pixels in front of the horopter (``horopter_mask.png``);
(b) a tracker-camera calibration session: a dark tracker sensor with a white tape
    marker on a tripod at N known positions, left/right PNG per position, the positions
    the tracker reported, the true marker centres in the camera frame and the true
    ``tracker2camera``.

Conventions are OpenCV's and those of :mod:`pointshape.calibration.rig`: camera frames
x right, y down, z forward; ``x_right = R x_left + T``; each camera toed in by half the
vergence about its own y axis toward the other, so the optical axes meet at
``B / (2 tan(v / 2))`` on the midline. The world frame is the object file's (z up, the
table at z = 0); the tracker frame comes from the object file's ``tracker2world``.

Everything is seeded: the same scene file gives the same files, byte for byte.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from pointshape.errors import ConfigError, InputError
from pointshape.frames import (
    check_transform,
    euler_zyx_from_matrix,
    invert_transform,
    transform_points,
)
from pointshape.rig import StereoRig, matrix_about_y, subtended_cos

__all__ = [
    "SceneConfig",
    "calibration_positions",
    "grid_mesh",
    "horopter_mask",
    "load_scene",
    "make_rig",
    "noise_texture",
    "object_meshes",
    "plane_mesh",
    "primitive_meshes",
    "render_cameras",
    "revolved_mesh",
    "rig_json",
    "simulate_stereo",
]

Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------------------- the rig


def _camera2head(side: str, baseline_m: float, vergence_deg: float) -> np.ndarray:
    """``camera_left2head`` or ``camera_right2head`` of a symmetric head, shape (4, 4).

    The head frame: origin midway between the camera centres, x toward the right camera,
    y down, z along the bisector of the optical axes; each camera toed in by half the
    vergence about its own y axis.
    """
    sign = 1.0 if side == "left" else -1.0
    T = np.eye(4)
    T[:3, :3] = matrix_about_y(sign * math.radians(vergence_deg) / 2.0)
    T[0, 3] = -sign * baseline_m / 2.0
    return T


def render_cameras(rig: StereoRig, near: float = 0.05, far: float = 20.0):
    """Left and right :class:`pointshape.render.PinholeCamera` of a rig, for the renderer."""
    from pointshape.render import PinholeCamera

    w, h = rig.image_size
    return [
        PinholeCamera(rig.camera(s)[0], rig.world2camera(s), w, h, near, far)
        for s in ("left", "right")
    ]


def rig_json(rig: StereoRig, tracker2world: np.ndarray | None = None) -> dict[str, Any]:
    """The simulator's rig JSON: :meth:`StereoRig.to_dict` plus ``camera_right2world``,
    ``head2world`` and, given ``tracker2world``, ``tracker2camera`` (tracker to left camera)
    and ``tracker2world``."""
    out = rig.to_dict()
    out.pop("tracker2camera", None)
    out["camera_right2world"] = rig.camera_right2world.tolist()
    out["head2world"] = rig.head2world.tolist()
    if tracker2world is not None:
        t2w = check_transform(tracker2world)
        out["tracker2camera"] = (invert_transform(rig.camera_left2world) @ t2w).tolist()
        out["tracker2world"] = t2w.tolist()
    return out


def make_rig(
    image_size: Sequence[int] = (640, 480),
    fx: float = 800.0,
    fy: float | None = None,
    cx: float | None = None,
    cy: float | None = None,
    baseline_m: float = 0.10,
    vergence_deg: float | Literal["fixate"] = 0.0,
    position: Sequence[float] = (0.40, -0.72, 0.33),
    look_at: Sequence[float] = (0.40, 0.0, 0.15),
    up: Sequence[float] = (0.0, 0.0, 1.0),
) -> StereoRig:
    """Build a virtual stereo head.

    Parameters
    ----------
    image_size : (int, int)
        ``(width, height)``.
    fx, fy, cx, cy : float
        Intrinsics, pixels; ``fy`` defaults to ``fx``, the principal point to the image
        centre ``((w - 1) / 2, (h - 1) / 2)``.
    baseline_m : float
        Distance between the camera centres.
    vergence_deg : float or "fixate"
        Angle between the optical axes; ``"fixate"`` verges on ``look_at``.
    position : (3,) float
        Midpoint of the camera centres, world frame.
    look_at : (3,) float
        Point the head faces (on the bisector of the optical axes).
    up : (3,) float
        World direction that is up in the images.

    Returns
    -------
    rig : StereoRig
        Identical pinhole cameras, no distortion; :attr:`StereoRig.head2world` is the head.
    """
    from pointshape.render import look_at as _look_at

    w, h = (int(v) for v in image_size)
    if w < 16 or h < 16:
        raise InputError(f"image_size must be at least 16 x 16, got {w} x {h}")
    fy = fx if fy is None else fy
    cx = (w - 1) / 2.0 if cx is None else cx
    cy = (h - 1) / 2.0 if cy is None else cy
    if not (fx > 0 and fy > 0):
        raise InputError(f"focal lengths must be > 0, got fx={fx}, fy={fy}")
    if not baseline_m > 0:
        raise InputError(f"baseline_m must be > 0, got {baseline_m}")
    world2head = _look_at(position, look_at, up)
    if vergence_deg == "fixate":
        dist = float(np.linalg.norm(np.asarray(look_at, float) - np.asarray(position, float)))
        vergence_deg = math.degrees(2.0 * math.atan(baseline_m / 2.0 / dist))
    vergence_deg = float(vergence_deg)
    if not 0.0 <= vergence_deg < 90.0:
        raise InputError(f"vergence_deg must be in [0, 90), got {vergence_deg}")
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
    left2head = _camera2head("left", float(baseline_m), vergence_deg)
    right2head = _camera2head("right", float(baseline_m), vergence_deg)
    left2right = invert_transform(right2head) @ left2head
    return StereoRig(
        image_size=(w, h),
        K_left=K,
        dist_left=np.zeros(5),
        K_right=K.copy(),
        dist_right=np.zeros(5),
        R=left2right[:3, :3],
        T=left2right[:3, 3],
        vergence_deg=vergence_deg,
        camera_left2world=invert_transform(world2head) @ left2head,
    )


def horopter_mask(depth: np.ndarray, rig: StereoRig) -> np.ndarray:
    """Pixels of the left image whose 3-D point lies in front of the horopter.

    A point ``P`` is inside the Vieth-Mueller circle (between the cameras and the
    zero-disparity surface) when the angle the two camera centres subtend at ``P``
    exceeds the vergence angle (the angle they subtend at the fixation point).

    Parameters
    ----------
    depth : ndarray, shape (h, w)
        Left-camera depth, metres (inf where nothing was hit).
    rig : StereoRig

    Returns
    -------
    mask : ndarray of bool, shape (h, w)
    """
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    K = rig.K_left
    z = depth.astype(np.float64)
    finite = np.isfinite(z)
    z = np.where(finite, z, 1.0)
    P = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    cr = invert_transform(rig.left2right)[:3, 3]  # right camera centre, left frame
    cos = subtended_cos(P, cr)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return finite & (angle > rig.vergence_deg)


# ------------------------------------------------------------------------------ geometry


def noise_texture(
    height: int, width: int, cell_px: float, rng: np.random.Generator, octaves: int = 2
) -> np.ndarray:
    """Multi-octave value noise (bicubic-interpolated random grids), contrast-stretched.

    Written here because no library at hand makes seeded procedural textures; the
    finest octave has cells of ``cell_px / 2**(octaves - 1)`` texels.

    Returns
    -------
    noise : ndarray, shape (height, width), float64 in [0, 1]
    """
    import cv2

    acc = np.zeros((height, width))
    amp, total = 1.0, 0.0
    for k in range(octaves):
        c = max(cell_px / 2**k, 1.0)
        gh, gw = int(math.ceil(height / c)) + 3, int(math.ceil(width / c)) + 3
        grid = rng.random((gh, gw))
        up = cv2.resize(grid, (int(gw * c), int(gh * c)), interpolation=cv2.INTER_CUBIC)
        acc += amp * up[:height, :width]
        total += amp
        amp *= 0.7
    acc /= total
    lo, hi = np.percentile(acc, [1.0, 99.0])
    return np.clip((acc - lo) / max(hi - lo, 1e-9), 0.0, 1.0)


def _colour_texture(
    height: int,
    width: int,
    cell_px: float,
    base: Sequence[float],
    contrast: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """A noise texture around a base colour, shape (h, w, 3) uint8."""
    n = noise_texture(height, width, cell_px, rng)
    tint = noise_texture(height, width, cell_px * 4, rng)
    base = np.asarray(base, dtype=np.float64)
    rgb = base * (1.0 - contrast + 2.0 * contrast * n[..., None])
    rgb *= (0.9 + 0.2 * tint)[..., None]
    return np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


def revolved_mesh(
    center: np.typing.ArrayLike,
    axis: np.typing.ArrayLike,
    height: float,
    radius_bottom: float,
    radius_top: float,
    n_around: int = 96,
    n_along: int = 8,
) -> dict[str, np.ndarray]:
    """Lateral surface of a cylinder or cone frustum, with UVs (u around, v along the axis).

    Parameters
    ----------
    center : (3,) float
        Midpoint of the axis segment.
    axis : (3,) float
        Direction of the axis (normalised here).
    height, radius_bottom, radius_top : float
        Metres.

    Returns
    -------
    mesh : dict
        ``vertices`` (n, 3), ``triangles`` (m, 3) (outward), ``uvs`` (3 m, 2).
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    th = np.linspace(0.0, 2.0 * np.pi, n_around + 1)
    f = np.linspace(0.0, 1.0, n_along + 1)
    s = (f - 0.5) * height
    r = radius_bottom + (radius_top - radius_bottom) * f
    radial = np.cos(th)[None, :, None] * e1 + np.sin(th)[None, :, None] * e2
    verts = np.asarray(center, float) + s[:, None, None] * a + r[:, None, None] * radial
    verts = verts.reshape(-1, 3)
    uv = np.stack(np.meshgrid(th / (2 * np.pi), f), axis=-1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(n_along), np.arange(n_around), indexing="ij")
    p00 = (i * (n_around + 1) + j).ravel()
    p01, p10 = p00 + 1, p00 + n_around + 1
    p11 = p10 + 1
    tri = np.concatenate([np.c_[p00, p01, p11], np.c_[p00, p11, p10]]).astype(np.int32)
    return {"vertices": verts, "triangles": tri, "uvs": uv[tri.ravel()]}


def plane_mesh(
    origin: np.typing.ArrayLike,
    u_axis: np.typing.ArrayLike,
    v_axis: np.typing.ArrayLike,
    size_u: float,
    size_v: float,
    n: int = 8,
) -> dict[str, np.ndarray]:
    """A rectangle ``origin + a u_axis + b v_axis`` (a in [0, size_u], b in [0, size_v]),
    both windings, with UVs; ``n`` x ``n`` quads."""
    o = np.asarray(origin, float)
    eu = np.asarray(u_axis, float) / np.linalg.norm(u_axis)
    ev = np.asarray(v_axis, float) / np.linalg.norm(v_axis)
    a, b = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    verts = o + a.ravel()[:, None] * size_u * eu + b.ravel()[:, None] * size_v * ev
    uv = np.c_[a.ravel(), b.ravel()]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    p00 = (i * (n + 1) + j).ravel()
    p01, p10 = p00 + 1, p00 + n + 1
    p11 = p10 + 1
    tri = np.concatenate([np.c_[p00, p10, p11], np.c_[p00, p11, p01]])
    tri = np.concatenate([tri, tri[:, ::-1]]).astype(np.int32)
    return {"vertices": verts, "triangles": tri, "uvs": uv[tri.ravel()]}


def _box_mesh(center: np.ndarray, R: np.ndarray, size: Sequence[float]) -> dict[str, np.ndarray]:
    half = np.asarray(size, float) / 2.0
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    verts = center + (corners * half) @ R.T
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = []
    for a, b, c, d in faces:
        tri += [[a, b, c], [a, c, d], [a, c, b], [a, d, c]]  # both windings
    return {"vertices": verts, "triangles": np.array(tri, np.int32)}


def _disc_mesh(center: np.ndarray, axis: np.ndarray, radius: float, n: int = 48):
    a = axis / np.linalg.norm(axis)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    verts = np.vstack(
        [center, center + radius * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)]
    )
    k = np.arange(n)
    tri = np.c_[np.zeros(n, int), 1 + k, 1 + (k + 1) % n]
    return {"vertices": verts, "triangles": np.concatenate([tri, tri[:, ::-1]]).astype(np.int32)}


# ------------------------------------------------------------------------------- config


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RigConfig(_Model):
    """The virtual head (see :func:`make_rig`)."""

    image_size: tuple[int, int] = (640, 480)
    fx: float = Field(800.0, gt=0)
    fy: float | None = Field(None, gt=0)
    cx: float | None = None
    cy: float | None = None
    baseline_m: float = Field(0.10, gt=0, le=2)
    position: Vec3 = (0.40, -0.72, 0.33)
    look_at: Vec3 = (0.40, 0.0, 0.15)


class SurfaceConfig(_Model):
    """A textured rectangle: the table (horizontal, at z = 0) or the wall (vertical, facing -y)."""

    center: Vec3
    size: tuple[float, float] = Field(description="metres along its two sides")
    color: Vec3 = (0.55, 0.40, 0.25)
    #: Size of the coarsest texture feature, metres (finer octaves at 1/2 and 1/4).
    feature_m: float = Field(0.008, gt=0.0005, le=0.5)
    contrast: float = Field(0.6, ge=0, le=1)

    @model_validator(mode="after")
    def _positive(self) -> SurfaceConfig:
        if min(self.size) <= 0:
            raise ValueError(f"size must be > 0, got {list(self.size)}")
        return self


class PairConfig(_Model):
    """One stereo pair of the object scene."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    #: Vergence angle, degrees, or "fixate" (verge on the rig's look_at point).
    vergence_deg: float | Literal["fixate"] = 0.0
    #: Verge so that the optical axes meet this far from the baseline, metres (instead of
    #: ``vergence_deg``): ``v = 2 atan(B / (2 D))``.
    fixation_distance_m: float | None = Field(None, gt=0, le=100)
    #: Gaussian noise added to the 8-bit images (sensor noise), standard deviation.
    noise_std: float = Field(0.0, ge=0, le=50)
    depth: bool = True
    disparity: bool = False
    horopter_mask: bool = False

    @model_validator(mode="after")
    def _disparity_needs_parallel(self) -> PairConfig:
        if self.fixation_distance_m is not None and self.vergence_deg != 0.0:
            raise ValueError("give vergence_deg or fixation_distance_m, not both")
        if self.disparity and (self.vergence_deg != 0.0 or self.fixation_distance_m):
            raise ValueError(
                "disparity ground truth is written only for vergence_deg 0 "
                "(parallel cameras: the images are already rectified)"
            )
        if self.vergence_deg != "fixate" and not 0 <= float(self.vergence_deg) < 90:
            raise ValueError(f"vergence_deg must be in [0, 90), got {self.vergence_deg}")
        return self


class CalibrationConfig(_Model):
    """The tracker-camera calibration session (paper V-B, Fig. 11)."""

    name: str = Field("calibration", pattern=r"^[A-Za-z0-9_.-]+$")
    n_positions: int = Field(25, ge=3, le=500)
    vergence_deg: float = Field(0.0, ge=0, lt=90)
    #: Marker depth range in the left camera, metres.
    depth_range_m: tuple[float, float] = (0.50, 0.90)
    #: Keep the marker this far from the image borders, both cameras, pixels.
    margin_px: float = Field(50.0, ge=0)
    #: Lowest marker height above the table, metres.
    min_height_m: float = Field(0.04, ge=0)
    #: RMS (3-D) of the noise on the reported tracker positions, metres (Liberty floor ~0.8 mm).
    tracker_noise_rms_m: float = Field(0.0008, ge=0, le=0.05)
    #: RMS of the noise on the reported orientation angles, degrees.
    orientation_noise_deg: float = Field(0.2, ge=0, le=10)
    #: Sensor body (dark), metres: along its x, y and z (z = the tape's normal).
    sensor_size_m: Vec3 = (0.028, 0.023, 0.015)
    #: Side of the square white tape on the sensor's front face, metres.
    tape_size_m: float = Field(0.014, gt=0, le=0.1)
    #: Where the tape centre is in the sensor frame (the point the tracker reports is the
    #: sensor origin), metres.
    marker_offset_m: Vec3 = (0.0, 0.0, 0.0)
    #: Largest tilt of the tape's normal away from the head, degrees.
    max_tilt_deg: float = Field(20.0, ge=0, le=60)
    noise_std: float = Field(0.0, ge=0, le=50)

    @model_validator(mode="after")
    def _range(self) -> CalibrationConfig:
        lo, hi = self.depth_range_m
        if not 0 < lo < hi:
            raise ValueError(f"depth_range_m must be 0 < near < far, got {[lo, hi]}")
        return self


class SceneConfig(_Model):
    """A stereo scene file (``configs/scenes/*.yaml``)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    seed: int = Field(0, ge=0)
    #: Object file (relative to the scene file) or a name in ``configs/objects``.
    object: str = "wine_bottle"
    #: Coarsest texture feature on the object, metres.
    object_feature_m: float = Field(0.006, gt=0.0005, le=0.5)
    #: 4x4 tracker-to-world transform; default: the object file's ``tracker2world``.
    tracker2world: list[list[float]] | None = None
    rig: RigConfig = RigConfig()
    table: SurfaceConfig = SurfaceConfig(center=(0.40, -0.10, 0.0), size=(1.2, 0.9))
    wall: SurfaceConfig | None = SurfaceConfig(
        center=(0.40, 0.35, 0.45), size=(1.6, 0.9), color=(0.45, 0.50, 0.58), feature_m=0.012
    )
    background: Vec3 = (1.0, 1.0, 1.0)
    pairs: list[PairConfig] = Field(
        default_factory=lambda: [PairConfig(name="bottle", disparity=True)]
    )
    calibration: CalibrationConfig | None = CalibrationConfig()
    #: Compression level of the PNGs (0-9).
    png_compression: int = Field(9, ge=0, le=9)

    @model_validator(mode="after")
    def _unique_names(self) -> SceneConfig:
        names = [p.name for p in self.pairs] + ([self.calibration.name] if self.calibration else [])
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"pair / session names repeat: {', '.join(dup)}")
        return self


def load_scene(path: str | Path) -> tuple[SceneConfig, Path]:
    """Read and validate a scene file; errors name ``file:line`` and the key.

    Returns
    -------
    config : SceneConfig
    object_path : Path
        The object file it refers to (resolved).
    """
    from pointshape.io.yamlio import line_of, load_model
    from pointshape.sim.objects import resolve_object

    path = Path(path)
    cfg, lines = load_model(path, SceneConfig)
    ref = Path(cfg.object)
    cand = ref if ref.is_absolute() else path.parent / ref
    try:
        obj = cand if ref.suffix in (".yaml", ".yml") else resolve_object(cfg.object)
    except ConfigError as exc:
        raise ConfigError(f"{path}:{line_of(lines, ('object',))}: object: {exc}") from None
    if not Path(obj).exists():
        raise ConfigError(f"{path}:{line_of(lines, ('object',))}: object: {obj}: no such file")
    if cfg.tracker2world is not None:
        try:
            check_transform(cfg.tracker2world)
        except InputError as exc:
            raise ConfigError(
                f"{path}:{line_of(lines, ('tracker2world',))}: tracker2world: {exc}"
            ) from None
    return cfg, Path(obj)


# ---------------------------------------------------------------------------- the scenes


def _rig_for(
    cfg: SceneConfig, vergence: float | str, fixation_distance_m: float | None = None
) -> StereoRig:
    r = cfg.rig
    if fixation_distance_m is not None:
        vergence = math.degrees(2.0 * math.atan(r.baseline_m / 2.0 / fixation_distance_m))
    return make_rig(
        r.image_size, r.fx, r.fy, r.cx, r.cy, r.baseline_m, vergence, r.position, r.look_at
    )


def _surface_mesh(
    s: SurfaceConfig, vertical: bool, rng: np.random.Generator, textured: bool
) -> dict[str, Any]:
    c = np.asarray(s.center, float)
    su, sv = s.size
    if vertical:  # a wall facing -y: u along x, v along z
        origin = c - [su / 2, 0.0, sv / 2]
        m = plane_mesh(origin, [1, 0, 0], [0, 0, 1], su, sv)
    else:
        origin = c - [su / 2, sv / 2, 0.0]
        m = plane_mesh(origin, [1, 0, 0], [0, 1, 0], su, sv)
    spec: dict[str, Any] = {
        "vertices": m["vertices"],
        "triangles": m["triangles"],
        "shading": "unlit",
        "color": s.color,
    }
    if textured:
        texel = s.feature_m / 16.0  # 16 texels per coarsest cell: finest cells of 4 texels
        w = int(min(4096, max(16, round(su / texel))))
        h = int(min(4096, max(16, round(sv / texel))))
        cell = s.feature_m / (su / w)  # texels per coarsest feature (fewer if w was capped)
        spec["texture"] = _colour_texture(h, w, cell, s.color, s.contrast, rng)
        spec["uvs"] = m["uvs"]
    return spec


def grid_mesh(points: np.ndarray) -> dict[str, np.ndarray]:
    """A mesh of a parametric surface sampled on a grid, both windings, with UVs.

    Parameters
    ----------
    points : ndarray, shape (n_v + 1, n_u + 1, 3)
        Surface points at ``u = j / n_u``, ``v = i / n_v`` (rows along v).

    Returns
    -------
    mesh : dict
        ``vertices`` (n, 3), ``triangles`` (m, 3), ``uvs`` (3 m, 2).
    """
    nv, nu = points.shape[0] - 1, points.shape[1] - 1
    verts = points.reshape(-1, 3)
    uu, vv = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1))
    uv = np.c_[uu.ravel(), vv.ravel()]
    i, j = np.meshgrid(np.arange(nv), np.arange(nu), indexing="ij")
    p00 = (i * (nu + 1) + j).ravel()
    p01, p10 = p00 + 1, p00 + nu + 1
    p11 = p10 + 1
    tri = np.concatenate([np.c_[p00, p01, p11], np.c_[p00, p11, p10]])
    tri = np.concatenate([tri, tri[:, ::-1]]).astype(np.int32)
    return {"vertices": verts, "triangles": tri, "uvs": uv[tri.ravel()]}


def _n(length: float, step: float, lo: int) -> int:
    return int(max(lo, math.ceil(length / step)))


def _sphere_points(center, axis, radius: float, n_around: int = 96, n_along: int = 48):
    from pointshape.sim.objects import perpendicular_basis

    a = np.asarray(axis, float) / np.linalg.norm(axis)
    e1, e2 = perpendicular_basis(a)
    th = np.linspace(0.0, 2 * np.pi, n_around + 1)
    ph = np.linspace(0.0, np.pi, n_along + 1)
    d = (
        np.sin(ph)[:, None, None]
        * (np.cos(th)[None, :, None] * e1 + np.sin(th)[None, :, None] * e2)
        + np.cos(ph)[:, None, None] * a
    )
    return np.asarray(center, float) + radius * d


def _disc_points(center, axis, radius: float, n_around: int = 96, n_rings: int = 8):
    from pointshape.sim.objects import perpendicular_basis

    e1, e2 = perpendicular_basis(axis)
    th = np.linspace(0.0, 2 * np.pi, n_around + 1)
    r = np.linspace(0.0, radius, n_rings + 1)
    radial = np.cos(th)[None, :, None] * e1 + np.sin(th)[None, :, None] * e2
    return np.asarray(center, float) + r[:, None, None] * radial


def _planar_uvs(mesh: dict[str, np.ndarray], center, axis, radius: float) -> dict[str, Any]:
    """UVs of a disc by its in-plane coordinates (an even texture to the centre)."""
    from pointshape.sim.objects import perpendicular_basis

    e1, e2 = perpendicular_basis(axis)
    corners = mesh["vertices"][mesh["triangles"].ravel()] - np.asarray(center, float)
    uv = 0.5 + np.c_[corners @ e1, corners @ e2] / (2.0 * radius)
    return {**mesh, "uvs": np.clip(uv, 0.0, 1.0)}


def _textured(
    mesh: dict[str, np.ndarray],
    size_u: float,
    size_v: float,
    feature_m: float,
    colour: Sequence[float],
    contrast: float,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """A render spec: the mesh with a noise texture of ``feature_m`` features over a
    ``size_u`` x ``size_v`` (metres) parameter rectangle."""
    texel = feature_m / 16.0
    w = int(min(4096, max(16, round(size_u / texel))))
    h = int(min(4096, max(16, round(size_v / texel))))
    return {
        "vertices": mesh["vertices"],
        "triangles": mesh["triangles"],
        "uvs": mesh["uvs"],
        "texture": _colour_texture(h, w, 16.0, colour, contrast, rng),
        "shading": "unlit",
    }


#: Colours of the object's surfaces: glass, the lids and caps, the other primitives.
_GLASS = (0.16, 0.34, 0.16)
_PAPER = (0.92, 0.86, 0.70)
_LID = (0.45, 0.08, 0.10)
_CERAMIC = (0.70, 0.62, 0.40)


def _exposed(point: np.ndarray, prim, obj) -> bool:
    """Whether a point of ``prim``'s surface is outside every other primitive's solid."""
    return all(q.sdf(point[None])[0] > 1e-6 for q in obj.primitives if q is not prim)


def primitive_meshes(p, obj, feature_m: float, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Textured render meshes of a sphere, torus segment, box or plane (slab) primitive.

    The torus segment is its tube along the arc and a ball at each end (the solid of
    its signed distance); a box and a plane's slab are six textured faces.
    """
    from pointshape.sim.objects import Box, Plane, Sphere, TorusSegment

    if isinstance(p, Sphere):
        m = grid_mesh(_sphere_points(p.center, p.axis, p.radius))
        return [_textured(m, 2 * np.pi * p.radius, np.pi * p.radius, feature_m, _CERAMIC, 0.6, rng)]
    if isinstance(p, TorusSegment):
        half = math.radians(p.arc_deg) / 2.0
        arc_len = 2 * half * (p.major_radius + p.minor_radius)
        n_a = _n(arc_len, 0.002, 24)
        alpha = np.linspace(-half, half, n_a + 1)
        beta = np.linspace(0.0, 2 * np.pi, 49)
        pts = np.stack(
            [p.surface(np.full(beta.size, a), beta)[0] for a in alpha], axis=1
        )  # (beta, alpha, 3): u along the arc, v around the tube
        tube = grid_mesh(pts)
        out = [_textured(tube, arc_len, 2 * np.pi * p.minor_radius, feature_m, _CERAMIC, 0.6, rng)]
        for a in (-half, half):
            c = p.center + p.major_radius * p._dir(np.array([a]))[0]
            m = grid_mesh(_sphere_points(c, p.axis, p.minor_radius, 48, 24))
            circ = 2 * np.pi * p.minor_radius
            out.append(_textured(m, circ, circ / 2, feature_m, _CERAMIC, 0.6, rng))
        return out
    if isinstance(p, Box | Plane):
        b = p.as_box() if isinstance(p, Plane) else p
        out = []
        for k in range(3):
            i, j = [m for m in range(3) if m != k]
            su, sv = float(b.size[i]), float(b.size[j])
            for sign in (-1.0, 1.0):
                origin = (
                    b.center
                    + sign * b.size[k] / 2 * b.rotation[:, k]
                    - su / 2 * b.rotation[:, i]
                    - sv / 2 * b.rotation[:, j]
                )
                m = plane_mesh(origin, b.rotation[:, i], b.rotation[:, j], su, sv)
                out.append(_textured(m, su, sv, feature_m, _CERAMIC, 0.6, rng))
        return out
    raise InputError(f"the stereo simulator cannot draw primitive type {p.type!r}")


def object_meshes(obj, feature_m: float, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Textured render meshes of every primitive of a simulator object.

    Cylinders and frusta: the lateral surface (a paper label with print on the middle of
    the largest) and a textured lid on each end that is not inside another primitive.
    Spheres, torus segments (handles), boxes and planes (slabs): see
    :func:`primitive_meshes`. Every surface is textured so that a matcher has something
    to match (an untextured lid gave disparities interpolated from its rim).

    The lateral surfaces draw from ``rng`` first, in the object's order; everything else
    draws from a generator spawned from it, so adding those did not change the
    textures (nor the table's and wall's after them) of the shipped scenes.
    """
    from pointshape.sim.objects import Cylinder, Frustum

    if not obj.primitives:
        raise InputError(f"object {obj.name!r} has no primitive to draw")
    meshes = []
    revolved = [p for p in obj.primitives if isinstance(p, Cylinder | Frustum)]
    extra = rng.spawn(1)[0]
    biggest = max(revolved, key=lambda p: p.area()) if revolved else None
    for p in revolved:
        rb, rt = (float(x) for x in p.radius_at(np.array([-p.height / 2, p.height / 2])))
        m = revolved_mesh(p.center, p.axis, p.height, rb, rt)
        texel = feature_m / 16.0
        w = int(min(4096, max(16, round(2 * np.pi * max(rb, rt) / texel))))
        h = int(min(4096, max(16, round(p.height / texel))))
        tex = _colour_texture(h, w, 16.0, _GLASS, 0.7, rng)
        if p is biggest:  # a paper label with dark print on the middle of the body
            rows = slice(int(0.30 * h), int(0.70 * h))
            label = _colour_texture(rows.stop - rows.start, w, 16.0, _PAPER, 0.25, rng)
            ink = noise_texture(rows.stop - rows.start, w, 12.0, rng) > 0.62
            label[ink] = (label[ink] * 0.25).astype(np.uint8)
            tex[rows] = label
        meshes.append(
            {
                "vertices": m["vertices"],
                "triangles": m["triangles"],
                "uvs": m["uvs"],
                "texture": tex,
                "shading": "unlit",
            }
        )
    for p in revolved:
        for sign in (-1.0, 1.0):
            r = float(p.radius_at(np.array([sign * p.height / 2]))[0])
            c = p.center + sign * p.axis * p.height / 2
            if _exposed(c, p, obj):
                disc = _planar_uvs(grid_mesh(_disc_points(c, p.axis, r)), c, p.axis, r)
                meshes.append(_textured(disc, 2 * r, 2 * r, feature_m, _LID, 0.6, extra))
    for p in obj.primitives:
        if not isinstance(p, Cylinder | Frustum):
            meshes += primitive_meshes(p, obj, feature_m, extra)
    return meshes


def calibration_positions(
    rig: StereoRig, cfg: CalibrationConfig, rng: np.random.Generator, table_z: float = 0.0
) -> np.ndarray:
    """Marker centres for the calibration session, world frame, shape (n, 3).

    Stratified over the left image (a jittered grid of about sqrt(n) x sqrt(n) cells) and
    the depth range, kept ``margin_px`` inside both images and above the table.
    """
    w, h = rig.image_size
    n = cfg.n_positions
    m = cfg.margin_px
    K = rig.K_left
    cam2world = rig.camera_left2world
    out: list[np.ndarray] = []
    cols = int(math.ceil(math.sqrt(n * w / h)))
    rows = int(math.ceil(n / cols))
    cells = [(i, j) for i in range(rows) for j in range(cols)]
    order = rng.permutation(len(cells))
    depths = rng.permutation(np.linspace(0.0, 1.0, len(cells)))
    tries = 0
    k = 0
    while len(out) < n:
        tries += 1
        if tries > 200 * n:
            raise InputError(
                f"could not place {n} marker positions in view and above the "
                f"table; widen depth_range_m or lower margin_px/min_height_m"
            )
        i, j = cells[order[k % len(cells)]]
        frac = depths[k % len(cells)] if tries <= len(cells) else rng.random()
        u = m + (j + rng.random()) / cols * (w - 1 - 2 * m)
        v = m + (i + rng.random()) / rows * (h - 1 - 2 * m)
        lo, hi = cfg.depth_range_m
        z = lo + (frac + 0.2 * (rng.random() - 0.5)) * (hi - lo)
        z = float(np.clip(z, lo, hi))
        pc = np.array([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])
        pw = cam2world[:3, :3] @ pc + cam2world[:3, 3]
        ur = rig.project(pw[None], "right")[0]
        ok = (
            pw[2] >= table_z + cfg.min_height_m
            and m <= ur[0] <= w - 1 - m
            and m <= ur[1] <= h - 1 - m
        )
        if ok and all(np.linalg.norm(pw - q) > 0.04 for q in out):
            out.append(pw)
            k += 1
        elif tries > len(cells):
            k += 1
    return np.array(out)


def _sensor_pose(
    marker: np.ndarray, rig: StereoRig, cfg: CalibrationConfig, rng: np.random.Generator
) -> np.ndarray:
    """``sensor2world`` with the tape (sensor +z) facing the head, tilted at random."""
    from scipy.spatial.transform import Rotation

    head = rig.head2world[:3, 3]
    z = head - marker
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.c_[x, y, z]
    tilt = math.radians(cfg.max_tilt_deg) * math.sqrt(rng.random())
    phi = rng.uniform(0, 2 * np.pi)
    roll = rng.uniform(-np.pi, np.pi)
    tilt_axis = np.array([math.cos(phi), math.sin(phi), 0.0])
    R = (
        R
        @ Rotation.from_rotvec(tilt * tilt_axis).as_matrix()
        @ Rotation.from_rotvec([0.0, 0.0, roll]).as_matrix()
    )
    S = np.eye(4)
    S[:3, :3] = R
    S[:3, 3] = marker - R @ np.asarray(cfg.marker_offset_m, float)
    return S


def _sensor_meshes(sensor2world: np.ndarray, cfg: CalibrationConfig) -> list[dict[str, Any]]:
    R, o = sensor2world[:3, :3], sensor2world[:3, 3]
    off = np.asarray(cfg.marker_offset_m, float)
    tape_c = o + R @ off
    sx, sy, sz = cfg.sensor_size_m
    lift = 3e-4  # the tape sits on the front face, a hair above it
    body_c = tape_c - R[:, 2] * (sz / 2 + lift)
    body = _box_mesh(body_c, R, cfg.sensor_size_m)
    t = cfg.tape_size_m / 2
    tv = tape_c + np.array([[-t, -t, 0], [t, -t, 0], [t, t, 0], [-t, t, 0]]) @ R.T
    tt = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]], np.int32)
    low = float(body_c[2])
    stem_h = max(low, 1e-3)
    stem = revolved_mesh([body_c[0], body_c[1], low / 2], [0, 0, 1], stem_h, 0.005, 0.005, 24, 1)
    return [
        {
            "vertices": body["vertices"],
            "triangles": body["triangles"],
            "color": (0.07, 0.07, 0.08),
            "shading": "unlit",
        },
        {"vertices": tv, "triangles": tt, "color": (1.0, 1.0, 1.0), "shading": "unlit"},
        {
            "vertices": stem["vertices"],
            "triangles": np.concatenate([stem["triangles"], stem["triangles"][:, ::-1]]),
            "color": (0.15, 0.15, 0.15),
            "shading": "unlit",
        },
    ]


def _noisy(rgb: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    if std <= 0:
        return rgb
    noisy = rgb.astype(np.float64) + rng.normal(0.0, std, rgb.shape)
    return np.clip(np.round(noisy), 0, 255).astype(np.uint8)


def _png_bytes(rgb: np.ndarray, compression: int) -> bytes:
    from pointshape.io.images import encode_image

    return encode_image(rgb[..., ::-1], ".png", compression)


def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def _json(obj: Any) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def _csv(header: list[str], rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(header)
    for row in rows:
        wr.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])
    return buf.getvalue()


def simulate_stereo(
    scene_path: str | Path, out_dir: str | Path, *, command: str | None = None, worker=None
) -> dict[str, Any]:
    """Render a scene file's stereo pairs and calibration session into ``out_dir``.

    The folder is written atomically (:func:`pointshape.io.outdir.staged_output_dir`):
    ``truth.json``, ``README.md``, one folder per pair (``left.png``, ``right.png``,
    ``rig.json`` and, as configured, ``depth.npy``, ``disparity.npy``,
    ``horopter_mask.png``) and the calibration folder (``left_NNN.png``,
    ``right_NNN.png``, ``positions.csv``, ``pairs_truth.csv``, ``rig.json``).

    Parameters
    ----------
    scene_path : path-like
        Scene YAML (see ``configs/scenes/wine_bottle_table.yaml``).
    out_dir : path-like
        Output folder (replaced if pointshape made it).
    command : str, optional
        The command line, recorded in the README.
    worker : pointshape.render.RenderWorker, optional

    Returns
    -------
    summary : dict
        What was written and the truth (JSON-ready).

    Raises
    ------
    ConfigError
        Bad scene file.
    RenderError
        Offscreen rendering unavailable.
    """
    from pointshape.io.outdir import staged_output_dir
    from pointshape.render import render_pinhole_views
    from pointshape.sim.objects import load_object

    cfg, obj_path = load_scene(scene_path)
    obj = load_object(obj_path)
    tracker2world = (
        check_transform(cfg.tracker2world)
        if cfg.tracker2world is not None
        else np.asarray(obj.tracker2world, float)
    )
    rng = np.random.default_rng(cfg.seed)
    files: dict[str, bytes] = {}
    summary: dict[str, Any] = {
        "scene": cfg.name,
        "object": obj.name,
        "seed": cfg.seed,
        "pairs": {},
        "calibration": None,
    }
    table_z = float(cfg.table.center[2])

    if cfg.pairs:
        scene_meshes = object_meshes(obj, cfg.object_feature_m, rng)
        scene_meshes.append(_surface_mesh(cfg.table, False, rng, True))
        if cfg.wall is not None:
            scene_meshes.append(_surface_mesh(cfg.wall, True, rng, True))
    for pair in cfg.pairs:
        rig = _rig_for(cfg, pair.vergence_deg, pair.fixation_distance_m)
        (left, depth), (right, _) = render_pinhole_views(
            render_cameras(rig),
            meshes=scene_meshes,
            background=cfg.background,
            depth=True,
            worker=worker,
        )
        left, right = _noisy(left, pair.noise_std, rng), _noisy(right, pair.noise_std, rng)
        d = pair.name
        files[f"{d}/left.png"] = _png_bytes(left, cfg.png_compression)
        files[f"{d}/right.png"] = _png_bytes(right, cfg.png_compression)
        files[f"{d}/rig.json"] = _json(rig_json(rig, tracker2world)).encode()
        info: dict[str, Any] = {
            "vergence_deg": rig.vergence_deg,
            "fixation_distance_m": rig.to_dict()["fixation_distance_m"],
            "depth_range_m": [float(np.min(depth)), float(np.max(depth[np.isfinite(depth)]))],
        }
        if pair.depth:
            files[f"{d}/depth.npy"] = _npy_bytes(depth.astype(np.float32))
        if pair.disparity:
            with np.errstate(divide="ignore"):
                disp = np.where(
                    np.isfinite(depth), rig.K_left[0, 0] * rig.baseline_m / depth, np.nan
                )
            files[f"{d}/disparity.npy"] = _npy_bytes(disp.astype(np.float32))
            fin = np.isfinite(disp)
            info["disparity_range_px"] = [float(disp[fin].min()), float(disp[fin].max())]
        if pair.horopter_mask:
            mask = horopter_mask(depth, rig)
            files[f"{d}/horopter_mask.png"] = _png_bytes(
                np.repeat((mask * 255).astype(np.uint8)[..., None], 3, axis=2), cfg.png_compression
            )
            info["horopter_fraction"] = float(mask.mean())
        summary["pairs"][d] = info

    if cfg.calibration is not None:
        cal = cfg.calibration
        rig = _rig_for(cfg, cal.vergence_deg)
        world2tracker = invert_transform(tracker2world)
        world2cam = rig.world2camera("left")
        markers = calibration_positions(rig, cal, rng, table_z)
        flat = []
        table = cfg.table
        flat.append({**_surface_mesh(table, False, rng, False), "color": (0.42, 0.36, 0.30)})
        if cfg.wall is not None:
            flat.append({**_surface_mesh(cfg.wall, True, rng, False), "color": (0.30, 0.31, 0.33)})
        rows, pairs_rows = [], []
        sigma = cal.tracker_noise_rms_m / math.sqrt(3.0)
        for k, marker in enumerate(markers):
            s2w = _sensor_pose(marker, rig, cal, rng)
            (left, _), (right, _) = render_pinhole_views(
                render_cameras(rig),
                meshes=flat + _sensor_meshes(s2w, cal),
                background=cfg.background,
                depth=False,
                worker=worker,
            )
            left, right = _noisy(left, cal.noise_std, rng), _noisy(right, cal.noise_std, rng)
            ln, rn = f"left_{k:03d}.png", f"right_{k:03d}.png"
            files[f"{cal.name}/{ln}"] = _png_bytes(left, cfg.png_compression)
            files[f"{cal.name}/{rn}"] = _png_bytes(right, cfg.png_compression)
            s2t = world2tracker @ s2w
            reported = s2t[:3, 3] + rng.normal(0.0, sigma, 3)
            euler = np.degrees(euler_zyx_from_matrix(s2t[:3, :3]))
            euler = euler + rng.normal(0.0, cal.orientation_noise_deg, 3)
            m_cam = transform_points(world2cam, marker[None])[0]
            m_trk = transform_points(world2tracker, marker[None])[0]
            ul = rig.project(marker[None], "left")[0]
            ur = rig.project(marker[None], "right")[0]
            rows.append(
                [
                    k,
                    ln,
                    rn,
                    *map(float, reported),
                    *map(float, euler),
                    *map(float, m_cam),
                    *map(float, ul),
                    *map(float, ur),
                ]
            )
            pairs_rows.append([*map(float, m_trk), *map(float, m_cam)])
        files[f"{cal.name}/positions.csv"] = _csv(
            [
                "index",
                "left_image",
                "right_image",
                "tracker_x",
                "tracker_y",
                "tracker_z",
                "azimuth_deg",
                "elevation_deg",
                "roll_deg",
                "camera_x",
                "camera_y",
                "camera_z",
                "left_u",
                "left_v",
                "right_u",
                "right_v",
            ],
            rows,
        ).encode()
        files[f"{cal.name}/pairs_truth.csv"] = _csv(
            ["tracker_x", "tracker_y", "tracker_z", "camera_x", "camera_y", "camera_z"], pairs_rows
        ).encode()
        rd = rig_json(rig, tracker2world)
        files[f"{cal.name}/rig.json"] = _json(rd).encode()
        summary["calibration"] = {
            "folder": cal.name,
            "n_positions": len(markers),
            "tracker2camera": rd["tracker2camera"],
            "tracker_noise_rms_m": cal.tracker_noise_rms_m,
        }

    truth = {
        "scene": cfg.name,
        "description": cfg.description,
        "seed": cfg.seed,
        "object": {
            "name": obj.name,
            "file": cfg.object,
            "relative_to": str(scene_path),
            "primitives": [p.truth() for p in obj.primitives],
        },
        "table": cfg.table.model_dump(mode="json"),
        "wall": None if cfg.wall is None else cfg.wall.model_dump(mode="json"),
        "tracker2world": tracker2world.tolist(),
        "rig": rig_json(_rig_for(cfg, 0.0), tracker2world),
        "pairs": summary["pairs"],
        "calibration": summary["calibration"],
        "units": "metres, pixels (OpenCV: top-left pixel centre at (0, 0)), degrees",
    }
    files["truth.json"] = _json(truth).encode()
    files["README.md"] = _readme(
        cfg, summary, command or f"pointshape simulate-stereo {scene_path} --out {out_dir}"
    ).encode()
    with staged_output_dir(out_dir, [scene_path, obj_path]) as stage:
        for name, data in files.items():
            p = stage / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
    summary["out_dir"] = str(Path(out_dir).resolve())
    summary["files"] = sorted(files)
    return summary


def _readme(cfg: SceneConfig, summary: dict[str, Any], command: str) -> str:
    r = cfg.rig
    lines = [
        f"# Simulated stereo session: {cfg.name}",
        "",
        "Rendered by pointshape's stereo simulator (`pointshape.sim.stereo`, Open3D offscreen "
        "renderer), deterministic (seed "
        f"{cfg.seed}). Made with:",
        "",
        "```",
        command,
        "```",
        "",
        "## Rig",
        f"- two {r.image_size[0]}x{r.image_size[1]} pinhole cameras, fx = fy = {r.fx:g} px, "
        "principal point at the image centre, no distortion",
        f"- baseline {r.baseline_m:g} m; head at {list(r.position)} looking at "
        f"{list(r.look_at)} (world, metres, z up)",
        "- `rig.json` in each folder: `image_size`, `K_left`, `dist_left`, `K_right`, "
        "`dist_right`, `R`, `T` (OpenCV: x_right = R x_left + T, metres), `vergence_deg`, "
        "`fixation_distance_m` (null when parallel), `camera_left2world`, `tracker2camera` "
        "(truth: tracker coordinates to left camera coordinates), `tracker2world`",
        "",
        "## Contents",
    ]
    for name, info in summary["pairs"].items():
        p = next(pp for pp in cfg.pairs if pp.name == name)
        extra = [
            x
            for x, on in (
                ("depth.npy (float32 metres along the left optical axis, inf = nothing)", p.depth),
                (
                    "disparity.npy (float32 pixels, left image, d = fx B / Z; NaN = unknown)",
                    p.disparity,
                ),
                (
                    "horopter_mask.png (255 = in front of the horopter: the "
                    "camera centres subtend more than the vergence angle)",
                    p.horopter_mask,
                ),
            )
            if on
        ]
        lines.append(
            f"- `{name}/`: `left.png`, `right.png` (vergence {info['vergence_deg']:.3f}"
            f" deg, image noise std {p.noise_std:g})"
            + (", " if extra else "")
            + ", ".join(f"`{e.split(' ', 1)[0]}` {e.split(' ', 1)[1]}" for e in extra)
        )
    if summary["calibration"] is not None:
        c = summary["calibration"]
        cal = cfg.calibration
        t2c = np.asarray(c["tracker2camera"])
        lines += [
            f"- `{c['folder']}/`: tracker-camera calibration, {c['n_positions']} positions of "
            "a dark sensor with a white tape marker on a tripod: `left_NNN.png`, "
            "`right_NNN.png`; `positions.csv` (index, image names, the tracker's reported "
            f"sensor position in metres with {cal.tracker_noise_rms_m * 1000:g} mm RMS noise "
            "and its z-y'-x'' Euler angles in degrees, the true marker centre in the left "
            "camera frame, its true pixel positions left and right); `pairs_truth.csv` "
            "(noise-free `tracker_x..z, camera_x..z` of the marker centres, the "
            "`calibrate tracker-camera --pairs` format); `rig.json`.",
            "",
            "## Truth",
            "`tracker2camera` (maps tracker coordinates to left-camera coordinates):",
            "",
            "```",
            *("[" + ", ".join(f"{v: .6f}" for v in row) + "]" for row in t2c),
            "```",
            "",
            f"The marker centre is the tape centre; in the sensor frame it is at "
            f"{list(cal.marker_offset_m)} m from the point the tracker reports.",
        ]
    lines += [
        "",
        "`truth.json` holds the object's primitives (world frame), table, wall, rig "
        "and the numbers above.",
        "",
        "Licence: made by pointshape's simulator, under the project's licence "
        "(BSD-3-Clause); no third-party data.",
        "",
    ]
    return "\n".join(lines)
