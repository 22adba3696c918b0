"""Synthetic tracker-camera calibration sessions: a lightweight 2-D stand-in for the rendered
session of :mod:`pointshape.sim.stereo` (an anti-aliased marker disc drawn at the exact
projection of a 3-D point), for tests and for trying settings."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pointshape.calibration.marker import project_points
from pointshape.errors import InputError
from pointshape.io.images import write_image
from pointshape.io.outdir import atomic_write_text
from pointshape.io.rig import write_rig_json
from pointshape.rig import StereoRig, as_rig

__all__ = [
    "draw_disc",
    "random_workspace_points",
    "render_marker_pair",
    "synthetic_rig",
    "write_synthetic_session",
]


def synthetic_rig(
    image_size: tuple[int, int] = (640, 480),
    focal_px: float = 800.0,
    baseline_m: float = 0.10,
    vergence_deg: float = 0.0,
) -> StereoRig:
    """A stereo rig like the paper's (two 640x480 Guppy cameras 10 cm apart), no distortion.

    Parallel cameras turned to ``vergence_deg`` with ``StereoRig.with_vergence``
    (each toed in by half of it).

    Returns
    -------
    rig : StereoRig
    """

    w, h = image_size
    K = np.array([[focal_px, 0.0, (w - 1) / 2], [0.0, focal_px, (h - 1) / 2], [0.0, 0.0, 1.0]])
    rig = StereoRig(
        image_size=(w, h),
        K_left=K,
        dist_left=np.zeros(5),
        K_right=K.copy(),
        dist_right=np.zeros(5),
        R=np.eye(3),
        T=np.array([-baseline_m, 0.0, 0.0]),
    )
    return rig.with_vergence(vergence_deg) if vergence_deg else rig


def draw_disc(
    image: np.ndarray,
    center: np.typing.ArrayLike,
    radius_px: float,
    level: float,
    supersample: int = 8,
) -> np.ndarray:
    """Paint an exactly anti-aliased disc into a float image, in place (and return it).

    Each pixel gets the disc's area coverage (sampled on a ``supersample`` grid)
    blended toward ``level``. Written by hand because ``cv2.circle`` with
    ``LINE_AA`` and sub-pixel ``shift`` misplaces the disc by up to ~0.1 px,
    which is more than the detector's error and would blur the tests.

    Parameters
    ----------
    image : ndarray of float32, shape (h, w)
    center : array-like, shape (2,)
        (u, v) in pixels, pixel centres at integers.
    radius_px : float
    level : float
        Brightness of the disc (0..1).
    supersample : int

    Returns
    -------
    image : ndarray, shape (h, w)
    """
    u, v = (float(c) for c in np.asarray(center, dtype=np.float64).reshape(2))
    h, w = image.shape
    x0, x1 = max(int(np.floor(u - radius_px)) - 1, 0), min(int(np.ceil(u + radius_px)) + 2, w)
    y0, y1 = max(int(np.floor(v - radius_px)) - 1, 0), min(int(np.ceil(v + radius_px)) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return image
    s = int(supersample)
    offs = (np.arange(s) + 0.5) / s - 0.5
    xs = (np.arange(x0, x1)[:, None] + offs[None, :]).reshape(-1)
    ys = (np.arange(y0, y1)[:, None] + offs[None, :]).reshape(-1)
    inside = ((xs[None, :] - u) ** 2 + (ys[:, None] - v) ** 2) <= radius_px**2
    cover = inside.reshape(y1 - y0, s, x1 - x0, s).mean(axis=(1, 3)).astype(np.float32)
    roi = image[y0:y1, x0:x1]
    roi += cover * (np.float32(level) - roi)
    return image


def render_marker_pair(
    point: np.typing.ArrayLike,
    rig: StereoRig,
    radius_m: float = 0.006,
    noise: float = 0.01,
    rng: np.random.Generator | None = None,
    extra_blobs: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw the marker (a bright anti-aliased disc on a dark sensor body) at a 3-D point.

    A lightweight 2-D stand-in for the rendered session, for tests: the disc is
    drawn at the exact projection of ``point`` with the projected radius.

    Parameters
    ----------
    point : array-like, shape (3,)
        Marker centre, metres, camera_left frame.
    rig : stereo rig (with ``image_size``)
    radius_m : float
        Marker radius.
    noise : float
        Standard deviation of the Gaussian image noise (0..1 scale).
    rng : Generator, optional
    extra_blobs : int
        Bright distractors to add (to test ambiguity).

    Returns
    -------
    left, right : ndarray of uint8, shape (h, w)
    """
    import cv2

    cams = as_rig(rig)
    if cams.image_size is None:
        raise InputError("render_marker_pair needs the rig's image_size")
    rng = np.random.default_rng(0) if rng is None else rng
    w, h = cams.image_size
    p = np.asarray(point, dtype=np.float64).reshape(1, 3)
    out = []
    for side in ("left", "right"):
        K, _, R, t = cams.camera(side)
        z = float((p @ R.T + t)[0, 2])
        uv = project_points(p, cams, side)[0]
        r_px = K[0, 0] * radius_m / z
        img = np.full((h, w), 0.05, np.float32)
        c = (int(round(uv[0] * 256)), int(round(uv[1] * 256)))
        half = int(round(2.2 * r_px * 256))
        cv2.rectangle(
            img,
            (c[0] - half, c[1] - half),
            (c[0] + half, c[1] + int(1.5 * half)),
            0.12,
            -1,
            cv2.LINE_AA,
            shift=8,
        )
        draw_disc(img, uv, r_px, 0.95)
        for _ in range(extra_blobs):
            draw_disc(img, rng.uniform([20, 20], [w - 20, h - 20]), r_px, 0.9)
        img += rng.normal(0.0, noise, img.shape).astype(np.float32)
        out.append(np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8))
    return out[0], out[1]


def write_synthetic_session(
    folder: str | Path,
    tracker2camera: np.typing.ArrayLike,
    camera_points: np.typing.ArrayLike,
    rig: StereoRig | None = None,
    tracker_noise_m: float = 0.0008,
    image_noise: float = 0.01,
    radius_m: float = 0.006,
    random_state: int | None = 0,
) -> Path:
    """Write a synthetic calibration session folder (the layout of
    :mod:`pointshape.calibration.session`).

    Parameters
    ----------
    folder : path
        Created if needed; files in it are overwritten.
    tracker2camera : array-like, shape (4, 4)
        The truth (written into ``rig.json``).
    camera_points : array-like, shape (n_positions, 3)
        Marker centres, metres, camera_left frame.
    rig : StereoRig, optional
        Default :func:`synthetic_rig`.
    tracker_noise_m : float
        3-D RMS of the Gaussian noise added to the tracker readings (the
        Liberty's static floor is about 0.8 mm).
    image_noise : float
        See :func:`render_marker_pair`.
    radius_m : float
    random_state : int or None

    Returns
    -------
    folder : Path
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rig = synthetic_rig() if rig is None else rig
    rng = np.random.default_rng(random_state)
    T = np.asarray(tracker2camera, dtype=np.float64)
    cam = np.asarray(camera_points, dtype=np.float64)
    c2t = np.linalg.inv(T)
    tracker = cam @ c2t[:3, :3].T + c2t[:3, 3]
    tracker = tracker + rng.normal(0.0, tracker_noise_m / np.sqrt(3.0), tracker.shape)
    write_rig_json(replace(rig, tracker2camera=T), folder / "rig.json")
    lines = ["index,left,right,tracker_x,tracker_y,tracker_z,marker_x,marker_y,marker_z"]
    for i, p in enumerate(cam):
        left, right = render_marker_pair(p, rig, radius_m, image_noise, rng)
        write_image(folder / f"left_{i:03d}.png", left)
        write_image(folder / f"right_{i:03d}.png", right)
        vals = ",".join(f"{v:.9f}" for v in (*tracker[i], *p))
        lines.append(f"{i},left_{i:03d}.png,right_{i:03d}.png,{vals}")
    atomic_write_text(folder / "positions.csv", "\n".join(lines) + "\n")
    return folder


def random_workspace_points(
    n: int,
    random_state: int | None = 0,
    x_m: tuple[float, float] = (-0.15, 0.15),
    y_m: tuple[float, float] = (-0.10, 0.10),
    z_m: tuple[float, float] = (0.45, 0.75),
) -> np.ndarray:
    """Uniform random marker positions in front of the left camera, shape (n, 3), metres."""
    rng = np.random.default_rng(random_state)
    return np.c_[rng.uniform(*x_m, n), rng.uniform(*y_m, n), rng.uniform(*z_m, n)]
