"""Orientation and scale of a shape by covariance matching (Nunez et al., paper IV-B).

A Gaussian's covariance :math:`\\Sigma` is matched against the ideal covariance
:math:`\\Sigma_\\Psi` of each basic shape under a rotation :math:`R` (intrinsic z-y'-x''
Euler angles) and diagonal scales :math:`L` (eq. 8),

.. math::

    \\Sigma \\approx (R L) \\Sigma_\\Psi (R L)^T,

minimising the Foerstner-Moonen distance (eq. 7)

.. math::

    d(\\Sigma_1, \\Sigma_2) = \\sqrt{\\sum_{i=1}^{3} \\ln^2 \\lambda_i(\\Sigma_1, \\Sigma_2)}

(:math:`\\lambda_i` the generalised eigenvalues) with Levenberg-Marquardt
(``scipy.optimize.least_squares(method="lm")``), started from the eigenvectors of
:math:`\\Sigma`. The ideal covariances are those of uniformly sampled unit surfaces:

- sphere of radius 1: :math:`I / 3`; one scale, the radius (a rotation means nothing, so
  the rotation is the identity);
- cylinder of radius 1 and height 1 (lateral surface, axis z): diag(1/2, 1/2, 1/12);
  scales (r, r, h): two free values, so the distance says how far the covariance is from
  having two equal eigenvalues;
- rectangle 1 x 1 (normal z): diag(1/12, 1/12, 0); scales (a, b, 0). Its covariance is
  singular, so a **noise floor** :math:`\\varepsilon` is added, as :math:`\\varepsilon I`, to
  both sides: to the data covariance (which may be singular too, for exactly planar points)
  and to every model (isotropic sensor noise on the ideal surface). An exactly constructed
  covariance is then matched at distance 0 with its exact scales, and a plane patch of
  thickness variance :math:`\\sigma^2` at :math:`|\\ln(1 + \\sigma^2 / \\varepsilon)|`. By
  default :math:`\\varepsilon = (0.01 \\cdot rms)^2` with
  :math:`rms = \\sqrt{\\operatorname{tr} \\Sigma}` the RMS distance of the points to their
  centroid; pass ``noise_floor`` (a variance, units^2) to use the sensor's noise instead.

The residual vector handed to LM holds the six independent entries of
:math:`\\log(D^{-1/2} R^T \\Sigma R D^{-1/2})` (off-diagonals times :math:`\\sqrt 2`), whose
squared norm is :math:`d^2`: six residuals for at most five parameters, as MINPACK's LM
requires. The eigenvector start is the exact optimum whenever the eigenvalues are distinct
(the distance is then the distance between the log-eigenvalue spectra), so LM usually stops
after one Jacobian; ``init=(rotation, scale)`` starts elsewhere.

The rotation maps the ideal shape's frame into the data's: ``rotation[:, 2]`` is the
cylinder's axis or the plane's normal (up to sign).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pointshape.errors import InputError
from pointshape.frames import euler_zyx_from_matrix
from pointshape.primitives.features import check_covariance, sorted_eigh

ShapeName = Literal["sphere", "cylinder", "plane"]
SHAPES: tuple[str, str, str] = ("sphere", "cylinder", "plane")

#: Default noise floor as a fraction of the RMS radius (the floor variance is its square
#: times tr(Sigma)).
FLOOR_FRACTION = 0.01

_IU = np.triu_indices(3)
_W = np.where(_IU[0] == _IU[1], 1.0, np.sqrt(2.0))


def _check_shape(shape: str) -> str:
    if shape not in SHAPES:
        raise InputError(f"unknown shape {shape!r}: expected one of {', '.join(SHAPES)}")
    return shape


def ideal_covariance(
    shape: ShapeName, scale: np.typing.ArrayLike = (1.0, 1.0, 1.0), noise_floor: float = 0.0
) -> np.ndarray:
    """Covariance of a uniformly sampled surface in its own frame.

    Parameters
    ----------
    shape : {"sphere", "cylinder", "plane"}
    scale : array-like, shape (3,)
        Sphere (r, r, r) (only the first is used); cylinder (r, r, h) (the first and the
        third); rectangle (a, b, ignored).
    noise_floor : float
        Variance added to the rectangle's normal direction (the plane's covariance is
        singular without it).

    Returns
    -------
    cov : ndarray, shape (3, 3)
        Sphere :math:`(r^2/3) I`; cylinder diag(r^2/2, r^2/2, h^2/12) (lateral surface, axis
        z); rectangle diag(a^2/12, b^2/12, noise_floor) (normal z).
    """
    _check_shape(shape)
    s = np.asarray(scale, dtype=np.float64)
    if s.shape != (3,) or not np.isfinite(s).all() or (s < 0).any():
        raise InputError(f"scale must be 3 finite values >= 0, got {scale!r}")
    if shape == "sphere":
        return np.eye(3) * s[0] ** 2 / 3.0
    if shape == "cylinder":
        return np.diag([s[0] ** 2 / 2.0, s[0] ** 2 / 2.0, s[2] ** 2 / 12.0])
    return np.diag([s[0] ** 2 / 12.0, s[1] ** 2 / 12.0, float(noise_floor)])


def _check_pd(cov: np.typing.ArrayLike, name: str) -> np.ndarray:
    arr = check_covariance(cov, name)
    w = np.linalg.eigvalsh(arr)
    if not w[0] > 1e-300 or w[0] <= 1e-14 * w[-1]:
        raise InputError(
            f"{name} is singular (eigenvalues {w.tolist()}): add a noise floor before the "
            "Foerstner distance"
        )
    return arr


def forstner_distance(S1: np.typing.ArrayLike, S2: np.typing.ArrayLike) -> float:
    """Foerstner-Moonen distance between two covariance matrices (paper eq. 7).

    .. math:: d = \\sqrt{\\sum_i \\ln^2 \\lambda_i}, \\quad \\det(S_1 - \\lambda S_2) = 0

    A metric on symmetric positive-definite matrices: symmetric, zero only for equal
    matrices, invariant under congruence :math:`S \\mapsto A S A^T` (A invertible).

    Parameters
    ----------
    S1, S2 : array-like, shape (3, 3)
        Symmetric positive-definite.

    Returns
    -------
    distance : float

    Raises
    ------
    InputError
        Wrong shape, NaN, not symmetric, or singular (add a noise floor first).

    Examples
    --------
    >>> import numpy as np
    >>> round(forstner_distance(np.diag([np.e, 1, 1]), np.eye(3)), 12)
    1.0
    """
    from scipy.linalg import eigh

    a = _check_pd(S1, "S1")
    b = _check_pd(S2, "S2")
    lam = eigh(a, b, eigvals_only=True)
    return float(np.sqrt(np.sum(np.log(lam) ** 2)))


@dataclass(frozen=True)
class CovarianceMatch:
    """Result of matching a covariance against one ideal shape.

    Attributes
    ----------
    shape : str
        "sphere", "cylinder" or "plane".
    rotation : ndarray, shape (3, 3)
        Ideal frame to data frame; column 2 is the cylinder axis / plane normal.
    euler_zyx : ndarray, shape (3,)
        The same rotation as intrinsic z-y'-x'' Euler angles, radians.
    scale : ndarray, shape (3,)
        Sphere (r, r, r); cylinder (r, r, h); plane (a, b, 0): the size of the uniformly
        sampled surface with this covariance, in the data's length unit.
    distance : float
        Foerstner-Moonen distance between the (floored) data covariance and the matched
        model at the optimum.
    noise_floor : float
        The floor variance used (added to the data covariance and the plane's normal).
    nfev : int
        Residual evaluations of the Levenberg-Marquardt run.
    """

    shape: str
    rotation: np.ndarray
    euler_zyx: np.ndarray
    scale: np.ndarray
    distance: float
    noise_floor: float
    nfev: int

    def model_covariance(self) -> np.ndarray:
        """:math:`(R L) \\Sigma_\\Psi (R L)^T` at the optimum, without the noise floor."""
        return self.rotation @ ideal_covariance(self.shape, self.scale) @ self.rotation.T

    def to_json(self) -> dict:
        """Plain-JSON form (lists and floats)."""
        return {
            "shape": self.shape,
            "rotation": self.rotation.tolist(),
            "euler_zyx": self.euler_zyx.tolist(),
            "scale": self.scale.tolist(),
            "distance": float(self.distance),
            "noise_floor": float(self.noise_floor),
        }


def _rot_zyx(angles: np.ndarray) -> np.ndarray:
    """``Rz(a) @ Ry(b) @ Rx(c)``: :func:`~pointshape.frames.matrix_from_euler_zyx` for one
    triple, written out because the LM loop calls it a few dozen times per fit and
    scipy's ``Rotation`` costs ~80 us a call."""
    ca, cb, cc = np.cos(angles)
    sa, sb, sc = np.sin(angles)
    return np.array(
        [
            [ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
            [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
            [-sb, cb * sc, cb * cc],
        ]
    )


def _log_residual(cov: np.ndarray, R: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Six entries of log(D^-1/2 R^T cov R D^-1/2), off-diagonals times sqrt(2)."""
    inv_sqrt = 1.0 / np.sqrt(d)
    m = (R.T @ cov @ R) * np.outer(inv_sqrt, inv_sqrt)
    w, v = np.linalg.eigh(m)
    log_m = (v * np.log(np.clip(w, 1e-300, None))) @ v.T
    return log_m[_IU] * _W


def _model_diag(shape: str, log_scales: np.ndarray, floor: float) -> np.ndarray:
    """Eigenvalues of the floored model (R L) Sigma_Psi (R L)^T + floor I in the ideal frame."""
    log_scales = np.clip(log_scales, -300.0, 300.0)  # LM may try wild steps: no overflow
    if shape == "sphere":
        d = np.full(3, np.exp(2.0 * log_scales[0]) / 3.0)
    elif shape == "cylinder":
        r2, h2 = np.exp(2.0 * log_scales)
        d = np.array([r2 / 2.0, r2 / 2.0, h2 / 12.0])
    else:
        a2, b2 = np.exp(2.0 * log_scales)
        d = np.array([a2 / 12.0, b2 / 12.0, 0.0])
    return d + floor


def _scales_from_diag(shape: str, d: np.ndarray, floor: float, tiny: float) -> np.ndarray:
    """Log-scales whose floored model has ideal-frame eigenvalues d (inverse of _model_diag)."""
    x = np.clip(d - floor, tiny, None)
    if shape == "sphere":
        return np.array([0.5 * np.log(3.0 * x[0])])
    if shape == "cylinder":
        return np.array([0.5 * np.log(2.0 * x[0]), 0.5 * np.log(12.0 * x[2])])
    return 0.5 * np.log(12.0 * x[:2])


def _eigen_start(shape: str, w: np.ndarray, v: np.ndarray, floor: float, tiny: float):
    """Rotation and log-scales from the eigen-decomposition of the floored covariance.

    This is the optimum whenever the eigenvalues are distinct: with the frames aligned, the
    distance is that between the log-spectra, minimised by geometric means.
    """
    lw = np.log(w)
    if shape == "sphere":
        return np.eye(3), _scales_from_diag(shape, np.full(3, np.exp(lw.mean())), floor, tiny)
    if shape == "plane":
        return v, _scales_from_diag(shape, w, floor, tiny)
    # cylinder: the axis is the eigenvector whose eigenvalue stands apart from the other two.
    if lw[1] - lw[2] <= lw[0] - lw[1]:  # long cylinder: axis = largest
        R, pair, axis = v[:, [1, 2, 0]], lw[1:], w[0]
    else:  # short cylinder: axis = smallest
        R, pair, axis = v, lw[:2], w[2]
    g = np.exp(pair.mean())
    return R, _scales_from_diag(shape, np.array([g, g, axis]), floor, tiny)


def match_covariance(
    cov: np.typing.ArrayLike,
    shape: ShapeName,
    *,
    noise_floor: float | None = None,
    floor_fraction: float = FLOOR_FRACTION,
    init: Literal["eigen"] | tuple = "eigen",
    rotation: Literal["free", "about_axis"] = "free",
) -> CovarianceMatch:
    """Rotation and scale that best map an ideal shape's covariance onto ``cov`` (paper IV-B).

    Parameters
    ----------
    cov : array-like, shape (3, 3)
        Covariance of one Gaussian (symmetric positive semi-definite, not zero).
    shape : {"sphere", "cylinder", "plane"}
    noise_floor : float, optional
        Floor variance (units^2) added to ``cov`` and to the plane's normal direction;
        default ``(floor_fraction * sqrt(tr cov))**2``.
    floor_fraction : float
        See ``noise_floor``.
    init : "eigen" or (rotation, scale)
        Start LM from the eigenvectors of ``cov`` (the paper's choice), or from a given
        rotation, shape (3, 3), and scale, shape (3,) (as in :class:`CovarianceMatch`). Far
        from the optimum (e.g. no rotation for a tilted cylinder) LM stops in a local
        minimum, which is why the paper starts from the eigenvectors.
    rotation : {"free", "about_axis"}
        ``"free"``: all three Euler angles are matched (the paper). ``"about_axis"``: the
        start's third column (a fitted cylinder's axis, a plane's normal) is held and only
        the angle about it and the scales are matched, so ``rotation[:, 2]`` is exactly
        that axis (use with ``init=(fitted frame, scale)``).

    Returns
    -------
    CovarianceMatch

    Raises
    ------
    InputError
        Invalid covariance, zero covariance, unknown shape, negative noise floor.
    """
    from scipy.optimize import least_squares

    _check_shape(shape)
    cov = check_covariance(cov)
    tr = float(np.trace(cov))
    if not tr > 0:
        raise InputError("cannot match a zero covariance (all points identical)")
    if noise_floor is None:
        if not (np.isfinite(floor_fraction) and floor_fraction > 0):
            raise InputError(f"floor_fraction must be > 0, got {floor_fraction!r}")
        floor = (floor_fraction**2) * tr
    else:
        floor = float(noise_floor)
        if not (np.isfinite(floor) and floor > 0):
            raise InputError(f"noise_floor must be a variance > 0, got {noise_floor!r}")
    reg = cov + floor * np.eye(3)
    w, v = sorted_eigh(reg)
    tiny = 1e-12 * tr
    if isinstance(init, str) and init == "eigen":
        R0, s0 = _eigen_start(shape, w, v, floor, tiny)
    elif isinstance(init, tuple | list) and len(init) == 2:
        from pointshape.frames import check_matrix

        try:
            R0 = check_matrix(init[0])
        except ValueError as exc:
            raise InputError(f"init rotation: {exc}") from None
        sc = np.asarray(init[1], dtype=np.float64)
        if sc.shape != (3,) or not (np.isfinite(sc).all() and (sc[:2] > 0).all()):
            raise InputError(f"init scale must be 3 finite values (first two > 0), got {init[1]!r}")
        if shape == "sphere":
            R0 = np.eye(3)
        s0 = {
            "sphere": np.log(sc[:1]),
            "cylinder": np.log(np.abs(sc[[0, 2]]) + tiny),
            "plane": np.log(sc[:2]),
        }[shape]
    else:
        raise InputError(f"init must be 'eigen' or a (rotation, scale) pair, got {init!r}")

    if rotation not in ("free", "about_axis"):
        raise InputError(f"rotation must be 'free' or 'about_axis', got {rotation!r}")
    if shape == "sphere":

        def fun(x):
            return _log_residual(reg, R0, _model_diag(shape, x, floor))

        x0 = s0
    elif rotation == "about_axis":

        def fun(x):
            R = R0 @ _rot_zyx(np.array([x[0], 0.0, 0.0]))
            return _log_residual(reg, R, _model_diag(shape, x[1:], floor))

        x0 = np.concatenate([np.zeros(1), s0])
    else:

        def fun(x):
            R = R0 @ _rot_zyx(x[:3])
            return _log_residual(reg, R, _model_diag(shape, x[3:], floor))

        x0 = np.concatenate([np.zeros(3), s0])
    sol = least_squares(fun, x0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    x = sol.x
    if shape == "sphere":
        R, log_s = R0, x
        scale = np.full(3, np.exp(log_s[0]))
    else:
        if rotation == "about_axis":
            R, log_s = R0 @ _rot_zyx(np.array([x[0], 0.0, 0.0])), x[1:]
        else:
            R, log_s = R0 @ _rot_zyx(x[:3]), x[3:]
        s = np.exp(log_s)
        if shape == "cylinder":
            scale = np.array([s[0], s[0], s[1]])
        else:
            # Order the in-plane sides a >= b (swap the first two axes, keep R proper).
            if s[1] > s[0]:
                R = R[:, [1, 0, 2]] * np.array([1.0, 1.0, -1.0])
                s = s[::-1]
            scale = np.array([s[0], s[1], 0.0])
    distance = float(np.linalg.norm(fun(x)))
    with warnings.catch_warnings():
        # At elevation +-90 degrees scipy warns of gimbal lock and sets roll to 0: still exact.
        warnings.simplefilter("ignore", UserWarning)
        euler = euler_zyx_from_matrix(R)
    return CovarianceMatch(shape, R, euler, scale, distance, floor, int(sol.nfev))


def match_all(cov: np.typing.ArrayLike, **kwargs) -> dict[str, CovarianceMatch]:
    """:func:`match_covariance` against every basic shape: the paper's :math:`d_\\Psi`.

    Parameters
    ----------
    cov : array-like, shape (3, 3)
    **kwargs
        Passed on (``noise_floor``, ``floor_fraction``); the same floor is used for all three
        shapes so their distances compare.

    Returns
    -------
    matches : dict
        ``{"sphere": CovarianceMatch, "cylinder": ..., "plane": ...}``;
        ``{k: m.distance for k, m in matches.items()}`` is :math:`d_\\Psi`, and its minimum
        the shape the covariance alone prefers.
    """
    return {shape: match_covariance(cov, shape, **kwargs) for shape in SHAPES}
