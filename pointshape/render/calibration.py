"""Figures of the tracker-camera calibration: the error-against-N plot (the paper's Fig. 12,
matplotlib) and fingertip overlays on the camera images (Fig. 13, OpenCV drawing)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pointshape.calibration.marker import project_points
from pointshape.calibration.tracker_camera import ErrorCurve
from pointshape.errors import InputError
from pointshape.io.outdir import atomic_write_bytes
from pointshape.rig import StereoRig, as_rig

__all__ = ["INDEX_BGR", "THUMB_BGR", "fingertip_overlay", "overlay_points", "plot_error_vs_n"]

#: Colours (BGR, as OpenCV draws) of the paper's Fig. 13: thumb red, index blue.
THUMB_BGR = (0, 0, 255)
INDEX_BGR = (255, 0, 0)


def plot_error_vs_n(curve: ErrorCurve, path: str | Path, title: str | None = None) -> Path:
    """Plot the reprojection error against N (like the paper's Fig. 12) into a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    try:
        ax.fill_between(
            curve.n,
            curve.min_px,
            curve.max_px,
            color="tab:blue",
            alpha=0.15,
            label="min-max over subsets",
        )
        ax.errorbar(
            curve.n,
            curve.mean_px,
            yerr=curve.std_px,
            fmt="o-",
            color="tab:blue",
            ms=4,
            capsize=2,
            label="mean ± std",
        )
        ax.set_xlabel("number of points used in the calibration")
        ax.set_ylabel("reprojection error (pixels)")
        ax.set_title(title or "Tracker-camera calibration: reprojection error against N")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


# --- overlays (Fig. 13) ---------------------------------------------------------------


def overlay_points(
    image: np.typing.ArrayLike,
    groups: Sequence[tuple[np.typing.ArrayLike, tuple[int, int, int]]],
    rig: StereoRig,
    camera: str = "left",
    radius_px: int = 3,
) -> tuple[np.ndarray, list[int]]:
    """Draw 3-D points (camera_left frame) projected into an image.

    Parameters
    ----------
    image : array-like, shape (h, w) or (h, w, 3)
        The image (grey or BGR, uint8); a copy is drawn on.
    groups : sequence of (points (n, 3), colour BGR)
        Point sets in the camera_left frame, metres, each in its colour.
    rig : stereo rig
    camera : {"left", "right"}
    radius_px : int

    Returns
    -------
    drawn : ndarray of uint8, shape (h, w, 3)
        BGR image.
    n_visible : list of int
        Points of each group that landed in the image in front of the camera.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8:
        if np.issubdtype(img.dtype, np.floating):
            img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
        else:
            raise InputError(f"Expected a uint8 or float image, got {img.dtype}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"Expected an image of shape (h, w) or (h, w, 3), got {img.shape}")
    img = np.ascontiguousarray(img.copy())
    cams = as_rig(rig)
    _, _, R, t = cams.camera(camera)
    h, w = img.shape[:2]
    counts = []
    for pts, colour in groups:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        front = (pts @ R.T + t)[:, 2] > 0
        uv = project_points(pts[front], cams, camera)
        inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        for u, v in uv[inside]:
            cv2.circle(
                img,
                (int(round(u * 16)), int(round(v * 16))),
                radius_px * 16,
                tuple(int(c) for c in colour),
                -1,
                cv2.LINE_AA,
                shift=4,
            )
        counts.append(int(inside.sum()))
    return img, counts


def fingertip_overlay(
    image: np.typing.ArrayLike,
    thumb_tracker: np.typing.ArrayLike,
    index_tracker: np.typing.ArrayLike,
    tracker2camera: np.typing.ArrayLike,
    rig: StereoRig,
    camera: str = "left",
    radius_px: int = 2,
) -> tuple[np.ndarray, list[int]]:
    """The paper's Fig. 13: fingertip points (tracker frame) in the image, thumb red, index blue.

    Parameters
    ----------
    image : array-like, shape (h, w) or (h, w, 3)
    thumb_tracker, index_tracker : array-like, shape (n, 3)
        Fingertip positions, metres, tracker frame.
    tracker2camera : array-like, shape (4, 4)
    rig : stereo rig
    camera : {"left", "right"}
    radius_px : int

    Returns
    -------
    drawn : ndarray of uint8, shape (h, w, 3)
    n_visible : list of int
        Thumb and index points drawn.
    """
    T = np.asarray(tracker2camera, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"Expected tracker2camera of shape (4, 4), got shape {T.shape}")

    def to_cam(p):
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        return p @ T[:3, :3].T + T[:3, 3]

    return overlay_points(
        image,
        [(to_cam(thumb_tracker), THUMB_BGR), (to_cam(index_tracker), INDEX_BGR)],
        rig,
        camera,
        radius_px,
    )
