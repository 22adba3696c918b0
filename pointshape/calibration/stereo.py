"""Chessboard stereo calibration with OpenCV (what the Bouguet toolbox did in the paper).

Steps, all OpenCV: ``findChessboardCorners`` (adaptive threshold, normalised image,
retried on a 2x enlarged image as OpenCV's ``stereo_calib`` sample does) and
``cornerSubPix`` (11x11 window) per image; ``calibrateCamera`` per camera;
``stereoCalibrateExtended`` from those intrinsics (intrinsics, distortion, R, T, E, F
and per-view errors); ``stereoRectify`` (zero disparity at infinity, maps, Q).

A view whose board is not found in the left or the right image is skipped and
listed in :attr:`StereoCalibration.views_skipped`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pointshape.calibration.rig import Rectification, StereoRig
from pointshape.errors import DataFormatError, InputError

__all__ = ["StereoCalibration", "board_points", "calibrate_stereo", "find_chessboard"]

_SUBPIX_CRITERIA = (3, 30, 0.01)  # cv2.TERM_CRITERIA_COUNT + EPS, 30 iterations, 0.01 px
_STEREO_CRITERIA = (3, 100, 1e-5)


def board_points(board: tuple[int, int], square: float) -> np.ndarray:
    """Object points of a chessboard's inner corners on the plane z = 0.

    Parameters
    ----------
    board : (int, int)
        Inner corners per row and per column, ``(columns, rows)``, e.g. ``(9, 6)``.
    square : float
        Side of one square, metres.

    Returns
    -------
    points : ndarray of float32, shape (columns * rows, 3)
        Row by row, in the order ``findChessboardCorners`` returns the corners.
    """
    cols, rows = _check_board(board)
    if not (math.isfinite(square) and square > 0):
        raise InputError(f"square size must be a positive length in metres, got {square}")
    pts = np.zeros((cols * rows, 3), np.float32)
    pts[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * np.float32(square)
    return pts


def _check_board(board: Sequence[int]) -> tuple[int, int]:
    b = tuple(int(v) for v in board)
    if len(b) != 2 or min(b) < 2:
        raise InputError(f"board must be (columns, rows) of inner corners, each >= 2, got {board}")
    return b[0], b[1]


def find_chessboard(image: np.ndarray, board: tuple[int, int] = (9, 6)) -> np.ndarray | None:
    """Find a chessboard's inner corners with sub-pixel accuracy.

    Parameters
    ----------
    image : ndarray, shape (h, w) or (h, w, 3)
        8-bit image (BGR if colour).
    board : (int, int)
        Inner corners ``(columns, rows)``.

    Returns
    -------
    corners : ndarray of float32, shape (columns * rows, 2), or None
        Pixel coordinates, or None if the board was not found.
    """
    import cv2

    cols, rows = _check_board(board)
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise InputError(
            f"Expected an 8-bit image of shape (h, w) or (h, w, 3), got {img.dtype} {img.shape}"
        )
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    for scale in (1, 2):  # like OpenCV's stereo_calib sample: retry on an enlarged image
        view = (
            img
            if scale == 1
            else cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
        )
        found, corners = cv2.findChessboardCorners(view, (cols, rows), flags)
        if found:
            corners = corners / scale
            corners = cv2.cornerSubPix(
                img, corners.astype(np.float32), (11, 11), (-1, -1), _SUBPIX_CRITERIA
            )
            return corners.reshape(-1, 2)
    return None


@dataclass(eq=False)
class StereoCalibration:
    """Result of :func:`calibrate_stereo`.

    Attributes
    ----------
    image_size : (int, int)
        ``(width, height)``.
    board : (int, int)
        Inner corners ``(columns, rows)``.
    square_m : float
        Square size, metres.
    rms_px : float
        RMS reprojection error of the stereo calibration over both cameras, pixels.
    rms_left_px, rms_right_px : float
        RMS of the single-camera calibrations.
    K_left, K_right : ndarray, shape (3, 3)
    dist_left, dist_right : ndarray, shape (5,)
        ``k1, k2, p1, p2, k3``.
    R : ndarray, shape (3, 3)
    T : ndarray, shape (3,)
        ``x_right = R x_left + T``, metres.
    E, F : ndarray, shape (3, 3)
        Essential and fundamental matrices.
    rectification : Rectification
        R1, R2, P1, P2, Q.
    per_view_rms_px : ndarray, shape (n_views, 2)
        RMS error of each used view, left and right camera.
    epipolar_error_px : float
        Mean distance of the corners from the epipolar lines of their partners
        (undistorted pixels), as OpenCV's sample reports it.
    rectified_y_error_px : float
        Mean ``|y_left - y_right|`` of the corners after rectification (0 = ideal).
    views_used : list of str
    views_skipped : list of dict
        ``{"view": name, "reason": ...}``.
    """

    image_size: tuple[int, int]
    board: tuple[int, int]
    square_m: float
    rms_px: float
    rms_left_px: float
    rms_right_px: float
    K_left: np.ndarray
    dist_left: np.ndarray
    K_right: np.ndarray
    dist_right: np.ndarray
    R: np.ndarray
    T: np.ndarray
    E: np.ndarray
    F: np.ndarray
    rectification: Rectification
    per_view_rms_px: np.ndarray
    epipolar_error_px: float
    rectified_y_error_px: float
    views_used: list[str] = field(default_factory=list)
    views_skipped: list[dict[str, str]] = field(default_factory=list)

    @property
    def baseline_m(self) -> float:
        """Distance between the camera centres, metres."""
        return float(np.linalg.norm(self.T))

    def to_rig(self, **kwargs: Any) -> StereoRig:
        """The calibrated cameras as a :class:`StereoRig` (``kwargs`` go to it: vergence,
        world pose ...)."""
        return StereoRig(
            image_size=self.image_size,
            K_left=self.K_left,
            dist_left=self.dist_left,
            K_right=self.K_right,
            dist_right=self.dist_right,
            R=self.R,
            T=self.T,
            **kwargs,
        )

    def summary(self) -> dict[str, Any]:
        """JSON-ready dict: the rig keys plus the calibration's errors and views."""
        r = self.rectification
        per_view = self.per_view_rms_px
        combined = np.sqrt((per_view**2).mean(axis=1)) if per_view.size else per_view
        out = self.to_rig().to_dict()
        out.update(
            {
                "rms_px": float(self.rms_px),
                "rms_left_px": float(self.rms_left_px),
                "rms_right_px": float(self.rms_right_px),
                "baseline_m": self.baseline_m,
                "E": self.E.tolist(),
                "F": self.F.tolist(),
                "R1": r.R1.tolist(),
                "R2": r.R2.tolist(),
                "P1": r.P1.tolist(),
                "P2": r.P2.tolist(),
                "Q": r.Q.tolist(),
                "per_view_rms_px": [float(v) for v in combined],
                "per_view_rms_px_left": [float(v) for v in per_view[:, 0]],
                "per_view_rms_px_right": [float(v) for v in per_view[:, 1]],
                "epipolar_error_px": float(self.epipolar_error_px),
                "rectified_y_error_px": float(self.rectified_y_error_px),
                "board": list(self.board),
                "square_m": float(self.square_m),
                "views_used": list(self.views_used),
                "views_skipped": list(self.views_skipped),
            }
        )
        return out

    def filestorage_text(self) -> str:
        """The calibration as OpenCV FileStorage YAML text (``cv2.FileStorage`` can read it)."""
        import cv2

        fs = cv2.FileStorage("calibration.yml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
        fs.write("image_width", int(self.image_size[0]))
        fs.write("image_height", int(self.image_size[1]))
        fs.write("board_width", int(self.board[0]))
        fs.write("board_height", int(self.board[1]))
        fs.write("square_size", float(self.square_m))
        fs.write("rms", float(self.rms_px))
        r = self.rectification
        for name, value in (
            ("K_left", self.K_left),
            ("dist_left", self.dist_left.reshape(1, -1)),
            ("K_right", self.K_right),
            ("dist_right", self.dist_right.reshape(1, -1)),
            ("R", self.R),
            ("T", self.T.reshape(3, 1)),
            ("E", self.E),
            ("F", self.F),
            ("R1", r.R1),
            ("R2", r.R2),
            ("P1", r.P1),
            ("P2", r.P2),
            ("Q", r.Q),
            ("per_view_rms", self.per_view_rms_px),
        ):
            fs.write(name, np.ascontiguousarray(value, dtype=np.float64))
        return fs.releaseAndGetString()

    def save(self, out_dir: str | Path, stem: str = "stereo_calibration") -> dict[str, Path]:
        """Write ``<stem>.yml`` (OpenCV FileStorage) and ``<stem>.json`` (rig keys and
        errors) into ``out_dir``, each atomically.

        Returns
        -------
        paths : dict
            ``{"yaml": Path, "json": Path}``.
        """
        from pointshape.io.outdir import atomic_write_json, atomic_write_text

        out_dir = Path(out_dir)
        return {
            "yaml": atomic_write_text(out_dir / f"{stem}.yml", self.filestorage_text()),
            "json": atomic_write_json(out_dir / f"{stem}.json", self.summary()),
        }


def _load_view(item: Any, side: str, index: int) -> tuple[np.ndarray, str]:
    if isinstance(item, str | Path):
        from pointshape.io.images import read_image

        return read_image(item, "gray"), str(item)
    arr = np.asarray(item)
    if arr.dtype != np.uint8 or arr.ndim not in (2, 3):
        raise InputError(
            f"pair {index} {side}: expected a path or an 8-bit image of shape "
            f"(h, w) or (h, w, 3), got {arr.dtype} {arr.shape}"
        )
    return arr, f"{side}[{index}]"


def _epipolar_error(pl: np.ndarray, pr: np.ndarray, calib: dict[str, np.ndarray]) -> float:
    """Mean distance of each corner from its partner's epipolar line (undistorted pixels)."""
    import cv2

    ul = cv2.undistortPoints(pl.reshape(-1, 1, 2), calib["K1"], calib["D1"], P=calib["K1"])
    ur = cv2.undistortPoints(pr.reshape(-1, 1, 2), calib["K2"], calib["D2"], P=calib["K2"])
    ll = cv2.computeCorrespondEpilines(ul, 1, calib["F"]).reshape(-1, 3)
    lr = cv2.computeCorrespondEpilines(ur, 2, calib["F"]).reshape(-1, 3)
    ul, ur = ul.reshape(-1, 2), ur.reshape(-1, 2)
    err = np.abs(ur[:, 0] * ll[:, 0] + ur[:, 1] * ll[:, 1] + ll[:, 2]) + np.abs(
        ul[:, 0] * lr[:, 0] + ul[:, 1] * lr[:, 1] + lr[:, 2]
    )
    return float(err.mean() / 2.0)


def calibrate_stereo(
    pairs: Sequence[tuple[Any, Any]],
    board: tuple[int, int] = (9, 6),
    square: float = 0.030,
    *,
    fix_k3: bool = True,
    min_views: int = 3,
    names: Sequence[str] | None = None,
) -> StereoCalibration:
    """Calibrate a stereo pair of cameras from chessboard views.

    Parameters
    ----------
    pairs : sequence of (left, right)
        Image paths or 8-bit arrays, one pair per view of the board.
    board : (int, int)
        Inner corners ``(columns, rows)``.
    square : float
        Square side in metres (Bouguet's board: 0.030).
    fix_k3 : bool
        Keep ``k3 = 0`` (Bouguet's default model; steadier with few views).
    min_views : int
        Fewest views with the board found in both images.
    names : sequence of str, optional
        View names for the report (default: the left file names).

    Returns
    -------
    StereoCalibration

    Raises
    ------
    InputError
        No pairs, the board found in fewer than ``min_views`` views (every skipped
        view is named), bad board or square.
    DataFormatError
        An image file is missing or unreadable, or images differ in size.
    """
    import cv2

    cols, rows = _check_board(board)
    obj = board_points((cols, rows), square)
    if len(pairs) == 0:
        raise InputError("no image pairs given")
    if min_views < 1:
        raise InputError(f"min_views must be >= 1, got {min_views}")
    size: tuple[int, int] | None = None
    first_name = ""
    used, skipped = [], []
    left_pts, right_pts = [], []
    for i, pair in enumerate(pairs):
        if len(pair) != 2:
            raise InputError(f"pair {i}: expected (left, right), got {len(pair)} items")
        img_l, name_l = _load_view(pair[0], "left", i)
        img_r, name_r = _load_view(pair[1], "right", i)
        name = names[i] if names is not None else Path(name_l).name
        for img, nm in ((img_l, name_l), (img_r, name_r)):
            this = (img.shape[1], img.shape[0])
            if size is None:
                size, first_name = this, nm
            elif this != size:
                raise DataFormatError(
                    f"image is {this[0]}x{this[1]} but {first_name} is {size[0]}x{size[1]}; "
                    "all calibration images must have the same size",
                    path=nm,
                )
        cl = find_chessboard(img_l, (cols, rows))
        cr = find_chessboard(img_r, (cols, rows))
        if cl is None or cr is None:
            where = " and ".join(s for s, c in (("left", cl), ("right", cr)) if c is None)
            skipped.append({"view": name, "reason": f"{cols}x{rows} board not found in {where}"})
            continue
        used.append(name)
        left_pts.append(cl.reshape(-1, 1, 2))
        right_pts.append(cr.reshape(-1, 1, 2))
    if len(used) < min_views:
        listed = "; ".join(f"{s['view']}: {s['reason']}" for s in skipped[:5])
        more = f" (and {len(skipped) - 5} more)" if len(skipped) > 5 else ""
        why = (
            f"; skipped: {listed}{more}. Check --board (inner corners, columns x rows) "
            "and the images"
            if skipped
            else "; add views"
        )
        raise InputError(
            f"the {cols}x{rows} chessboard was found in both images of {len(used)} of "
            f"{len(pairs)} pairs, need at least {min_views}{why}"
        )
    objs = [obj] * len(used)
    mono_flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms_l, K1, D1, _, _ = cv2.calibrateCamera(objs, left_pts, size, None, None, flags=mono_flags)
    rms_r, K2, D2, _, _ = cv2.calibrateCamera(objs, right_pts, size, None, None, flags=mono_flags)
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | mono_flags
    out = cv2.stereoCalibrateExtended(
        objs,
        left_pts,
        right_pts,
        K1,
        D1,
        K2,
        D2,
        size,
        None,
        None,
        flags=flags,
        criteria=_STEREO_CRITERIA,
    )
    rms, K1, D1, K2, D2, R, T, E, F, _, _, per_view = out
    rig = StereoRig(image_size=size, K_left=K1, dist_left=D1, K_right=K2, dist_right=D2, R=R, T=T)
    rect = rig.rectification
    pl = np.concatenate(left_pts).reshape(-1, 2)
    pr = np.concatenate(right_pts).reshape(-1, 2)
    epi = _epipolar_error(pl, pr, {"K1": K1, "D1": D1, "K2": K2, "D2": D2, "F": F})
    y_err = float(
        np.abs(rig.rectify_points(pl, "left")[:, 1] - rig.rectify_points(pr, "right")[:, 1]).mean()
    )
    return StereoCalibration(
        image_size=size,
        board=(cols, rows),
        square_m=float(square),
        rms_px=float(rms),
        rms_left_px=float(rms_l),
        rms_right_px=float(rms_r),
        K_left=K1,
        dist_left=D1.reshape(-1),
        K_right=K2,
        dist_right=D2.reshape(-1),
        R=R,
        T=T.reshape(-1),
        E=E,
        F=F,
        rectification=rect,
        per_view_rms_px=np.asarray(per_view, dtype=np.float64).reshape(-1, 2),
        epipolar_error_px=epi,
        rectified_y_error_px=y_err,
        views_used=used,
        views_skipped=skipped,
    )
