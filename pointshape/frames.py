"""Rigid transforms, Euler angles and the frame graph of a session.

Transforms are 4x4 homogeneous matrices named ``A2B``: they map coordinates
given in frame ``A`` to frame ``B``, so ``A2C = B2C @ A2B`` reads right.
Frames used by pointshape: ``tracker``, ``camera_left``, ``camera_right``,
``world``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from pointshape.errors import ConfigError, InputError

_ORTHONORMAL_TOL = 1e-6


def check_matrix(R: np.typing.ArrayLike) -> np.ndarray:
    """Coerce ``R`` to a float64 rotation matrix, shape (3, 3), or raise."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise InputError(f"Expected a rotation matrix of shape (3, 3), got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise InputError("Rotation matrix contains NaN or inf")
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > _ORTHONORMAL_TOL or np.linalg.det(R) < 0:
        raise InputError(
            f"Expected a proper rotation (R R^T = I, det R = +1), got |R R^T - I| = {err:.2g}, "
            f"det R = {np.linalg.det(R):.6f}"
        )
    return R


def check_transform(A2B: np.typing.ArrayLike) -> np.ndarray:
    """Coerce ``A2B`` to a float64 rigid transform, shape (4, 4), or raise."""
    A2B = np.asarray(A2B, dtype=np.float64)
    if A2B.shape != (4, 4):
        raise InputError(f"Expected a transform of shape (4, 4), got shape {A2B.shape}")
    if not np.all(np.isfinite(A2B)):
        raise InputError("Transform contains NaN or inf")
    if not np.allclose(A2B[3], [0.0, 0.0, 0.0, 1.0]):
        raise InputError(f"Expected last row [0, 0, 0, 1], got {A2B[3].tolist()}")
    check_matrix(A2B[:3, :3])
    return A2B


def transform_from(R: np.typing.ArrayLike, t: np.typing.ArrayLike) -> np.ndarray:
    """Build a 4x4 transform from a rotation matrix and a translation."""
    A2B = np.eye(4)
    A2B[:3, :3] = check_matrix(R)
    A2B[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return A2B


def invert_transform(A2B: np.typing.ArrayLike) -> np.ndarray:
    """Return ``B2A`` for a rigid transform ``A2B``."""
    A2B = check_transform(A2B)
    B2A = np.eye(4)
    B2A[:3, :3] = A2B[:3, :3].T
    B2A[:3, 3] = -A2B[:3, :3].T @ A2B[:3, 3]
    return B2A


def transform_points(A2B: np.typing.ArrayLike, points: np.typing.ArrayLike) -> np.ndarray:
    """Map points, shape (n_points, 3), from frame A to frame B."""
    A2B = np.asarray(A2B, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"Expected points of shape (n_points, 3), got shape {points.shape}")
    return points @ A2B[:3, :3].T + A2B[:3, 3]


def matrix_from_euler_zyx(angles: np.typing.ArrayLike, degrees: bool = False) -> np.ndarray:
    """Rotation matrices from intrinsic z-y'-x'' Euler angles.

    This is the Polhemus convention: azimuth about z, then elevation about the
    new y, then roll about the newest x; ``R = Rz(a) @ Ry(e) @ Rx(r)`` maps
    sensor coordinates to tracker coordinates.

    Parameters
    ----------
    angles : array-like, shape (3,) or (n, 3)
        (azimuth, elevation, roll).
    degrees : bool
        Whether the angles are in degrees (radians otherwise).

    Returns
    -------
    R : ndarray, shape (3, 3) or (n, 3, 3)
    """
    angles = np.asarray(angles, dtype=np.float64)
    return Rotation.from_euler("ZYX", angles, degrees=degrees).as_matrix()


def euler_zyx_from_matrix(R: np.typing.ArrayLike) -> np.ndarray:
    """Intrinsic z-y'-x'' Euler angles (radians), the inverse of :func:`matrix_from_euler_zyx`."""
    return Rotation.from_matrix(check_matrix(R)).as_euler("ZYX")


def split_transform_name(name: str) -> tuple[str, str]:
    """``"A2B"`` -> ``("A", "B")``.

    A frame name may hold the digit 2 (``station2``) but does not start with a digit, so the
    separator is the ``2`` followed by a non-digit: ``"station22world"`` is ``station2`` to
    ``world``, not ``station`` to ``2world``.

    Raises
    ------
    ConfigError
        No such ``2``, an empty side, or more than one way to read the name
        (``"a2b2c"``: use :meth:`FrameGraph.add` with the two names).
    """
    splits = [
        (name[:i], name[i + 1 :])
        for i, c in enumerate(name)
        if c == "2" and 0 < i < len(name) - 1 and not name[i + 1].isdigit()
    ]
    if not splits:
        raise ConfigError(f"transform name {name!r} is not of the form 'A2B'")
    if len(splits) > 1:
        ways = ", ".join(f"{a!r} to {b!r}" for a, b in splits)
        raise ConfigError(
            f"transform name {name!r} can be read as {ways}; add it with "
            "FrameGraph.add(src, dst, A2B)"
        )
    return splits[0]


class FrameGraph:
    """The transforms of one session; looks up any ``A2B`` by chaining edges.

    Parameters
    ----------
    transforms : mapping of str to array-like, optional
        Edges named ``"A2B"`` (for example ``{"tracker2world": T}``).
    """

    def __init__(self, transforms: Mapping[str, np.typing.ArrayLike] | None = None) -> None:
        self._edges: dict[str, dict[str, np.ndarray]] = {}
        for name, A2B in (transforms or {}).items():
            src, dst = split_transform_name(name)
            self.add(src, dst, A2B)

    def add(self, src: str, dst: str, A2B: np.typing.ArrayLike) -> None:
        """Add the transform ``src2dst`` (and its inverse)."""
        A2B = check_transform(A2B)
        self._edges.setdefault(src, {})[dst] = A2B
        self._edges.setdefault(dst, {})[src] = invert_transform(A2B)

    @property
    def frames(self) -> list[str]:
        return sorted(self._edges)

    def get(self, src: str, dst: str) -> np.ndarray:
        """Return ``src2dst``, chaining the stored transforms (breadth-first)."""
        if src == dst:
            return np.eye(4)
        parent: dict[str, tuple[str, np.ndarray]] = {src: (src, np.eye(4))}
        queue = deque([src])
        while queue:
            node = queue.popleft()
            for nxt, T in self._edges.get(node, {}).items():
                if nxt in parent:
                    continue
                parent[nxt] = (node, T @ parent[node][1])
                if nxt == dst:
                    return parent[nxt][1]
                queue.append(nxt)
        raise ConfigError(
            f"no transform from frame {src!r} to {dst!r}; known frames: {', '.join(self.frames)}"
        )
