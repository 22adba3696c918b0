"""Geometric least-squares fits of spheres, cylinders and planes to points.

Each fit minimises the orthogonal point-to-surface distances with
:func:`scipy.optimize.least_squares` (analytic Jacobians), optionally with a
robust loss (``soft_l1``, ``huber``, ``cauchy``) for left-over outliers, and
returns a :class:`~pointshape.primitives.model.Primitive` with the RMS residual
and standard errors of the parameters from the Jacobian at the solution:

.. math::

    \\operatorname{cov}(\\theta) = \\hat\\sigma^2 (J^T W J)^{-1}, \\qquad
    \\hat\\sigma^2 = \\frac{\\sum_i w_i r_i^2}{\\sum_i w_i - p}

with IRLS weights :math:`w_i = \\rho'(r_i^2 / f^2)` of the robust loss
(:math:`w_i = 1` for the plain least squares). Initialisation: an algebraic
(Kasa) sphere; for the cylinder, a vectorised search over axis directions, each
with an algebraic circle fit of the projected points, refined from the best
few; for the plane, PCA (the exact total-least-squares plane).

Directions are reported with a canonical sign: positive z component (positive x,
then y, when the vector lies in a coordinate plane).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from scipy.optimize import least_squares
from scipy.special import ndtri

from pointshape.cloud import check_points
from pointshape.errors import InputError
from pointshape.primitives.model import Primitive

Loss = Literal["linear", "soft_l1", "huber", "cauchy"]
LOSSES = ("linear", "soft_l1", "huber", "cauchy")
Solver = Literal["scipy", "fast"]
SOLVERS = ("scipy", "fast")

#: Relative singular-value threshold below which points count as collinear / coplanar.
_DEGENERATE_RTOL = 1e-7
#: Number of candidate axis directions searched to initialise a cylinder (hemisphere).
N_AXIS_DIRECTIONS = 96


# --------------------------------------------------------------------------- helpers
def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r)))


#: Gaussian consistency factor of the median absolute deviation, 1 / Phi^-1(3/4) = 1.4826
#: (the ``scale="normal"`` of :func:`scipy.stats.median_abs_deviation`).
NORMAL_MAD = float(1.0 / ndtri(0.75))

#: Free parameters of each shape in the BIC (a two-faced plane has one more; a cone is the
#: frustum the merge compares with a cylinder).
N_PARAMS = {"sphere": 4, "cylinder": 5, "plane": 3, "cone": 6}


def robust_scale(r: np.typing.ArrayLike, center: str = "zero") -> float:
    """Robust standard deviation of residuals: 1.4826 times their median absolute deviation.

    The same number as ``scipy.stats.median_abs_deviation(r, scale="normal",
    center=...)`` (tested). Written here with one ``np.partition`` because the merge calls
    it hundreds of times per retrieval on a few hundred residuals, where scipy's function
    costs 10-50 times more per call (array-API dispatch, a full ``np.median``).

    Parameters
    ----------
    r : array-like
        Residuals.
    center : {"zero", "median"}
        ``"zero"``: deviations from 0, for distances to a fitted surface (whose mean is 0
        by construction; a shifted surface must count as a bad fit). ``"median"``: the
        classical MAD about the median.

    Returns
    -------
    scale : float
        ``inf`` for no residuals.
    """
    a = np.asarray(r, dtype=np.float64).ravel()
    if not a.size:
        return float("inf")
    if center == "median":
        a = a - _median(a)
    elif center != "zero":
        raise InputError(f"center must be 'zero' or 'median', got {center!r}")
    return float(NORMAL_MAD * _median(np.abs(a)))


def _median(a: np.ndarray) -> float:
    """Median of a 1-D array by partition (np.median costs ~4x more on small arrays)."""
    k = a.size // 2
    part = np.partition(a, (k - 1, k) if a.size % 2 == 0 else k)
    return float(0.5 * (part[k - 1] + part[k]) if a.size % 2 == 0 else part[k])


def bic(n: int, scale: float, n_params: int, floor: float) -> float:
    """Bayesian information criterion of a fit with Gaussian residuals of ``scale``:
    ``n log(max(scale, floor)^2) + n_params log n`` (the merge's model choice)."""
    return float(n * np.log(max(scale * scale, floor * floor)) + n_params * np.log(n))


def _canonical(v: np.ndarray) -> np.ndarray:
    """Unit vector with a canonical sign: z > 0, else x > 0, else y > 0."""
    v = np.asarray(v, dtype=np.float64)
    v = v / np.linalg.norm(v)
    for i in (2, 0, 1):
        if abs(v[i]) > 1e-9:
            return v if v[i] > 0 else -v
    return v


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` has ~10 us of overhead per call)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make ``(e1, e2, d)`` a right-handed orthonormal frame."""
    d = d / np.sqrt(d @ d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(helper, d)
    e1 /= np.sqrt(e1 @ e1)
    return e1, _cross(d, e1)


def _frame(e1: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Right-handed frame with columns ``[e1, e2, d]`` (``e1`` re-orthogonalised against ``d``)."""
    e1 = e1 - (e1 @ d) * d
    e1 /= np.sqrt(e1 @ e1)
    return np.column_stack([e1, _cross(d, e1), d])


def _check_loss(loss: str, f_scale: float | None, solver: str = "scipy") -> None:
    if loss not in LOSSES:
        raise InputError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if solver == "fast" and loss != "linear":
        raise InputError(f"solver='fast' supports only loss='linear', got loss={loss!r}")
    if f_scale is not None and not (np.isfinite(f_scale) and f_scale > 0):
        raise InputError(f"f_scale must be a positive number of metres, got {f_scale!r}")


def _check_spread(points, min_points: int, shape: str, need: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate points and their spread; return (points, singular values of the centred points).

    ``need`` is the rank the fit needs: 2 (not collinear) or 3 (not coplanar).
    """
    x = check_points(points, min_points=min_points, name=f"points (to fit a {shape})")
    s = np.linalg.svd(x - x.mean(axis=0), compute_uv=False)
    if s[0] <= 1e-12 * max(1.0, np.abs(x).max()):
        raise InputError(f"Cannot fit a {shape}: all {x.shape[0]} points are identical")
    if s[1] <= _DEGENERATE_RTOL * s[0]:
        raise InputError(f"Cannot fit a {shape}: the {x.shape[0]} points are collinear")
    if need >= 3 and s[2] <= _DEGENERATE_RTOL * s[0]:
        raise InputError(
            f"Cannot fit a {shape}: the {x.shape[0]} points are coplanar "
            f"(a {shape} through them is undetermined)"
        )
    return x, s


def _irls_weights(r: np.ndarray, loss: str, f_scale: float) -> np.ndarray:
    """``rho'(z)`` of scipy's robust losses at ``z = (r / f_scale)^2`` (1 for linear)."""
    if loss == "linear":
        return np.ones_like(r)
    z = (r / f_scale) ** 2
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    return 1.0 / (1.0 + z)  # cauchy


def _covariance(jac: np.ndarray, r: np.ndarray, w: np.ndarray, skip: bool = False) -> np.ndarray:
    """``sigma^2 (J^T W J)^-1`` with the weighted residual variance; inf where undetermined
    (NaN when ``skip``: trial fits need no standard errors)."""
    n, p = jac.shape
    if skip:
        return np.full((p, p), np.nan)
    dof = float(w.sum()) - p
    if dof <= 0:
        return np.full((p, p), np.inf)
    sigma2 = float((w * r * r).sum()) / dof
    jtj = jac.T @ (w[:, None] * jac)
    try:
        cond = np.linalg.cond(jtj)
    except np.linalg.LinAlgError:
        cond = np.inf
    if not np.isfinite(cond) or cond > 1e14:
        return np.full((p, p), np.inf)
    return sigma2 * np.linalg.inv(jtj)


def _levenberg_marquardt(
    residual_jac: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    theta: np.ndarray,
    max_iter: int = 10,
    rtol: float = 1e-5,
) -> np.ndarray:
    """A bare Levenberg-Marquardt loop for small, well-started problems.

    Written by hand because scipy's ``least_squares`` costs ~0.2 ms of overhead per call,
    and the merge step (:mod:`pointshape.primitives.merge`) runs hundreds of trial fits of
    a few hundred points within the 0.3 s budget of a whole retrieval.
    """
    r, jac = residual_jac(theta)
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(max_iter):
        a = jac.T @ jac
        g = jac.T @ r
        while True:
            try:
                step = np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-30), -g)
            except np.linalg.LinAlgError:
                return theta
            r2, jac2 = residual_jac(theta + step)
            cost2 = float(r2 @ r2)
            if cost2 <= cost:
                break
            lam *= 10.0
            if lam > 1e8:
                return theta
        theta = theta + step
        improved = cost - cost2
        r, jac, cost = r2, jac2, cost2
        lam = max(lam * 0.3, 1e-9)
        if improved <= rtol * max(cost, 1e-300):
            break
    return theta


def _solve(
    residual_jac: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    theta0: np.ndarray,
    loss: str,
    f_scale: float | None,
    max_nfev: int | None = None,
    solver: str = "scipy",
) -> tuple[np.ndarray, float]:
    """Minimise the residuals of a combined residual/Jacobian function.

    ``solver="scipy"``: :func:`scipy.optimize.least_squares` (MINPACK LM for the plain
    loss, trust-region reflective for robust ones); ``"fast"``: :func:`_levenberg_marquardt`.
    Returns the solution and the ``f_scale`` used (estimated from the residuals at
    ``theta0`` as 2 x 1.4826 MAD when not given).
    """
    if solver == "fast":
        return _levenberg_marquardt(residual_jac, np.asarray(theta0, dtype=np.float64)), 1.0
    if loss != "linear" and f_scale is None:
        r0 = residual_jac(theta0)[0]
        f_scale = max(2.0 * robust_scale(r0, center="median"), 1e-9)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def get(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = residual_jac(theta)
        return cache[key]

    if loss == "linear" and len(theta0) <= len(residual_jac(theta0)[0]):
        # MINPACK Levenberg-Marquardt: far less overhead per call than "trf" on these
        # small problems (the merge step fits thousands of them).
        res = least_squares(
            lambda t: get(t)[0],
            theta0,
            jac=lambda t: get(t)[1],
            method="lm",
            x_scale="jac",
            max_nfev=max_nfev,
        )
    else:
        res = least_squares(
            lambda t: get(t)[0],
            theta0,
            jac=lambda t: get(t)[1],
            loss=loss,
            f_scale=1.0 if f_scale is None else f_scale,
            method="trf",
            x_scale="jac",
            max_nfev=max_nfev,
        )
    return res.x, (1.0 if f_scale is None else f_scale)


# --------------------------------------------------------------------------- sphere
def _sphere_algebraic(x: np.ndarray) -> tuple[np.ndarray, float]:
    """Kasa fit ``|x|^2 = 2 c.x + (r^2 - |c|^2)``, linear least squares on centred points."""
    m = x.mean(axis=0)
    y = x - m
    a = np.column_stack([2.0 * y, np.ones(len(y))])
    sol, *_ = np.linalg.lstsq(a, (y * y).sum(axis=1), rcond=None)
    c = sol[:3]
    r2 = sol[3] + c @ c
    return c + m, float(np.sqrt(max(r2, 1e-24)))


def _sphere_residual_jac(x: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = x - theta[:3]
    dist = np.maximum(np.linalg.norm(y, axis=1), 1e-15)
    jac = np.empty((len(x), 4))
    jac[:, :3] = -y / dist[:, None]
    jac[:, 3] = -1.0
    return dist - theta[3], jac


def fit_sphere(
    points: np.typing.ArrayLike,
    *,
    loss: Loss = "linear",
    f_scale: float | None = None,
    center0: np.typing.ArrayLike | None = None,
    radius0: float | None = None,
    solver: Solver = "scipy",
    gate: float | None = None,
) -> Primitive | None:
    """Fit a sphere by geometric least squares.

    Minimises :math:`\\sum_i \\rho((\\lVert x_i - c \\rVert - r)^2)` over the centre
    :math:`c` and radius :math:`r`, starting from the algebraic (Kasa) fit.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        At least 4 points, not coplanar.
    loss : {"linear", "soft_l1", "huber", "cauchy"}
        Robust loss of :func:`scipy.optimize.least_squares`.
    f_scale : float, optional
        Soft inlier margin of the robust loss, metres (default: 2 x 1.4826 MAD of the
        initial residuals).
    center0 : array-like, shape (3,), optional
        Initial centre (with ``radius0``) instead of the algebraic fit.
    radius0 : float, optional
    solver : {"scipy", "fast"}
        ``"scipy"``: :func:`scipy.optimize.least_squares`; ``"fast"``: a short hand-written
        Levenberg-Marquardt loop (plain loss only) for many small trial fits; it leaves the
        standard errors NaN.
    gate : float, optional
        For trial fits: return ``None`` at once when the initial (algebraic) guess has a
        robust residual scale (1.4826 median absolute residual) above ``gate`` metres.

    Returns
    -------
    Primitive or None
        ``type="sphere"``, ``center``, ``radius``, ``rms``, ``std_errors`` with
        ``radius`` and ``center`` (metres).

    Raises
    ------
    InputError
        Fewer than 4 points, NaN, identical, collinear or coplanar points, bad loss.
    """
    _check_loss(loss, f_scale, solver)
    x, _ = _check_spread(points, 4, "sphere", need=3)
    if center0 is not None and radius0 is not None:
        c0, r0 = np.asarray(center0, dtype=np.float64).reshape(3), float(radius0)
    else:
        c0, r0 = _sphere_algebraic(x)
    if gate is not None and robust_scale(np.linalg.norm(x - c0, axis=1) - r0) > gate:
        return None
    theta, f = _solve(
        lambda t: _sphere_residual_jac(x, t), np.r_[c0, r0], loss, f_scale, solver=solver
    )
    r, jac = _sphere_residual_jac(x, theta)
    if theta[3] < 0:  # the residual is symmetric in the radius' sign
        theta[3] = -theta[3]
        r, jac = _sphere_residual_jac(x, theta)
    cov = _covariance(jac, r, _irls_weights(r, loss, f), skip=solver == "fast")
    return Primitive(
        type="sphere",
        center=theta[:3].copy(),
        radius=float(theta[3]),
        rms=float(np.sqrt(np.mean(r * r))),
        n_points=len(x),
        std_errors={
            "radius": float(np.sqrt(cov[3, 3])),
            "center": float(np.sqrt(np.trace(cov[:3, :3]))),
        },
    )


# --------------------------------------------------------------------------- cylinder
def _fibonacci_hemisphere(n: int) -> np.ndarray:
    """``n`` roughly uniform unit vectors on the upper hemisphere (z >= 0)."""
    i = np.arange(n) + 0.5
    z = 1.0 - i / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def _circle_scores(y: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Algebraic circle fit of the points projected along each direction, vectorised.

    Parameters
    ----------
    y : ndarray, shape (n, 3)
        Centred points.
    dirs : ndarray, shape (D, 3)
        Unit candidate axes.

    Returns
    -------
    scale : ndarray, shape (D,)
        Robust scale (1.4826 median absolute residual) of the circle fit in each
        projection.
    centers : ndarray, shape (D, 3)
        Circle centres (points on the candidate axes), in the centred frame.
    radii : ndarray, shape (D,)
    """
    helper = np.where(np.abs(dirs[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(helper, dirs)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(dirs, e1)
    u = e1 @ y.T  # (D, n)
    v = e2 @ y.T
    b = u * u + v * v
    n = u.shape[1]
    su, sv = u.sum(1), v.sum(1)
    ata = np.empty((len(dirs), 3, 3))
    ata[:, 0, 0] = 4 * (u * u).sum(1)
    ata[:, 0, 1] = ata[:, 1, 0] = 4 * (u * v).sum(1)
    ata[:, 1, 1] = 4 * (v * v).sum(1)
    ata[:, 0, 2] = ata[:, 2, 0] = 2 * su
    ata[:, 1, 2] = ata[:, 2, 1] = 2 * sv
    ata[:, 2, 2] = n
    atb = np.stack([2 * (u * b).sum(1), 2 * (v * b).sum(1), b.sum(1)], axis=1)
    ata += np.eye(3) * (1e-12 * np.trace(ata, axis1=1, axis2=2))[:, None, None]
    sol = np.linalg.solve(ata, atb[..., None])[..., 0]
    cu, cv = sol[:, 0], sol[:, 1]
    radii = np.sqrt(np.maximum(sol[:, 2] + cu * cu + cv * cv, 1e-24))
    du, dv = u - cu[:, None], v - cv[:, None]
    resid = np.sqrt(du * du + dv * dv) - radii[:, None]  # (np.hypot is 4x slower)
    # robust_scale of each direction's residuals at once (the upper median for an even
    # count: one partition along the rows)
    k = resid.shape[1] // 2
    rms = NORMAL_MAD * np.partition(np.abs(resid), k, axis=1)[:, k]
    centers = cu[:, None] * e1 + cv[:, None] * e2
    return rms, centers, radii


def _axis_coordinates(
    x: np.ndarray,
    a: float,
    b: float,
    u: float,
    v: float,
    p0: np.ndarray,
    d0: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points ``x`` against the axis ``d = (d0 + a e1 + b e2) / |.|`` through
    ``p = p0 + u e1 + v e2``, the parametrisation of the cylinder and cone fits.

    Returns
    -------
    gn : float
        ``|d0 + a e1 + b e2|`` (the Jacobians divide by it).
    d : ndarray, shape (3,)
    t : ndarray, shape (n,)
        Position of each point along the axis.
    w : ndarray, shape (n, 3)
        Offset of each point from the axis.
    rho : ndarray, shape (n,)
        ``|w|``, at least 1e-15.
    """
    g = d0 + a * e1 + b * e2
    gn = np.linalg.norm(g)
    d = g / gn
    y = x - (p0 + u * e1 + v * e2)
    t = y @ d
    w = y - t[:, None] * d
    rho = np.maximum(np.linalg.norm(w, axis=1), 1e-15)
    return gn, d, t, w, rho


def _cylinder_residual_jac(
    x: np.ndarray, theta: np.ndarray, p0: np.ndarray, d0: np.ndarray, e1: np.ndarray, e2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residual ``|(x - p) - ((x - p).d) d| - R`` and its Jacobian.

    ``theta = (a, b, u, v, R)``: axis ``d = (d0 + a e1 + b e2) / |.|``, axis point
    ``p = p0 + u e1 + v e2`` (written out by hand: no library has this parametrisation).
    """
    a, b, u, v, radius = theta
    gn, _, t, w, rho = _axis_coordinates(x, a, b, u, v, p0, d0, e1, e2)
    we1 = (w @ e1) / rho
    we2 = (w @ e2) / rho
    jac = np.empty((len(x), 5))
    jac[:, 0] = -t * we1 / gn
    jac[:, 1] = -t * we2 / gn
    jac[:, 2] = -we1
    jac[:, 3] = -we2
    jac[:, 4] = -1.0
    return rho - radius, jac


def fit_cylinder(
    points: np.typing.ArrayLike,
    *,
    loss: Loss = "linear",
    f_scale: float | None = None,
    axis0: np.typing.ArrayLike | None = None,
    n_starts: int = 2,
    n_directions: int = N_AXIS_DIRECTIONS,
    solver: Solver = "scipy",
    gate: float | None = None,
) -> Primitive | None:
    """Fit a finite cylinder by geometric least squares.

    Minimises the squared distances to the cylinder surface over the axis direction
    (2 parameters), a point on the axis (2), and the radius. The height is the extent
    of the points along the axis and the centre the midpoint of that axis segment.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        At least 6 points, not coplanar.
    loss, f_scale
        As in :func:`fit_sphere`.
    axis0 : array-like, shape (3,), optional
        A guess of the axis, scored along with the searched directions.
    n_starts : int
        How many of the best-scored directions are refined by least squares.
    n_directions : int
        Candidate directions (over a hemisphere, plus the three principal axes) scored
        by an algebraic circle fit of the projected points.
    solver : {"scipy", "fast"}
        As in :func:`fit_sphere`.
    gate : float, optional
        For trial fits: return ``None`` when the best searched direction's circle fit has a
        robust scale above ``3 * gate``, or the refined fit's exceeds ``gate`` metres.

    Returns
    -------
    Primitive or None
        ``type="cylinder"``, ``center``, ``axis`` (unit), ``radius``, ``height``,
        ``frame``, ``rms``, ``std_errors`` with ``radius``, ``center`` (of the axis line,
        perpendicular to it; metres) and ``axis_deg``.

    Raises
    ------
    InputError
        Fewer than 6 points, NaN, identical, collinear or coplanar points, bad loss.
    """
    _check_loss(loss, f_scale, solver)
    if n_starts < 1 or n_directions < 1:
        raise InputError(f"n_starts and n_directions must be >= 1, got {n_starts}, {n_directions}")
    x, _ = _check_spread(points, 6, "cylinder", need=3)
    m = x.mean(axis=0)
    y = x - m
    _, _, vt = np.linalg.svd(y, full_matrices=False)
    cands = [_fibonacci_hemisphere(n_directions), vt]
    if axis0 is not None:
        a0 = np.asarray(axis0, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(a0)) or np.linalg.norm(a0) == 0:
            raise InputError(f"axis0 must be a finite non-zero vector, got {a0.tolist()}")
        cands.append((a0 / np.linalg.norm(a0))[None])
    dirs = np.vstack(cands)
    # Scoring directions needs no more than ~128 points (an even subsample).
    rms, centers, radii = _circle_scores(y[:: len(y) // 128 + 1], dirs)
    starts = list(np.argsort(rms)[:n_starts])
    if gate is not None and rms[starts[0]] > 3.0 * gate:  # hopeless even before refining
        return None
    best = None
    for k in starts:
        d0 = dirs[k]
        e1, e2 = _basis(d0)
        p0 = m + centers[k]

        def fun(t, p0=p0, d0=d0, e1=e1, e2=e2):
            return _cylinder_residual_jac(x, t, p0, d0, e1, e2)

        theta, f = _solve(
            fun, np.array([0.0, 0.0, 0.0, 0.0, radii[k]]), loss, f_scale, solver=solver
        )
        r = fun(theta)[0]
        cost = float(np.sum(r * r))
        if best is None or cost < best[0]:
            best = (cost, theta, p0, d0, e1, e2, f, r)
    if gate is not None and robust_scale(best[7]) > gate:
        return None
    _, theta, p0, d0, e1, e2, f, _ = best
    g = d0 + theta[0] * e1 + theta[1] * e2
    d = _canonical(g)
    p = p0 + theta[2] * e1 + theta[3] * e2
    radius = abs(float(theta[4]))
    # Re-centre the parametrisation at the solution for clean standard errors.
    t = (x - p) @ d
    p = p + d * t.mean()
    f1, f2 = _basis(d)
    r, jac = _cylinder_residual_jac(x, np.array([0.0, 0.0, 0.0, 0.0, radius]), p, d, f1, f2)
    cov = _covariance(jac, r, _irls_weights(r, loss, f), skip=solver == "fast")
    t = (x - p) @ d
    tmin, tmax = float(t.min()), float(t.max())
    center = p + d * 0.5 * (tmin + tmax)
    return Primitive(
        type="cylinder",
        center=center,
        axis=d,
        radius=radius,
        height=tmax - tmin,
        frame=_frame(f1, d),
        rms=float(np.sqrt(np.mean(r * r))),
        n_points=len(x),
        std_errors={
            "radius": float(np.sqrt(cov[4, 4])),
            "center": float(np.sqrt(cov[2, 2] + cov[3, 3])),
            "axis_deg": float(np.degrees(np.sqrt(cov[0, 0] + cov[1, 1]))),
        },
    )


# --------------------------------------------------------------------------- plane
def _plane_residual_jac(
    x: np.ndarray,
    theta: np.ndarray,
    c0: np.ndarray,
    n0: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    two_sided: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """One face: ``n.(x - c0) - s``; two faces: ``|n.(x - c0) - s| - h``; with Jacobians.

    ``theta = (a, b, s[, h])``, ``n = (n0 + a e1 + b e2) / |.|``.
    """
    a, b, s = theta[:3]
    g = n0 + a * e1 + b * e2
    gn = np.linalg.norm(g)
    n = g / gn
    y = x - c0
    dist = y @ n
    # d(n.y)/da = y.(I - n n^T) e1 / |g|
    ye1 = (y @ e1 - dist * (n @ e1)) / gn
    ye2 = (y @ e2 - dist * (n @ e2)) / gn
    r = dist - s
    if not two_sided:
        return r, np.column_stack([ye1, ye2, -np.ones(len(x))])
    sign = np.where(r >= 0, 1.0, -1.0)
    jac = np.column_stack([sign * ye1, sign * ye2, -sign, -np.ones(len(x))])
    return np.abs(r) - theta[3], jac


def fit_plane(
    points: np.typing.ArrayLike,
    *,
    loss: Loss = "linear",
    f_scale: float | None = None,
    two_sided: bool | Literal["auto"] = False,
    solver: Solver = "scipy",
    gate: float | None = None,
    min_area: bool = True,
) -> Primitive | None:
    """Fit a plane (a bounded rectangle) by orthogonal least squares.

    The plain fit is PCA (exact total least squares); a robust loss refines it with
    :func:`scipy.optimize.least_squares`. ``two_sided=True`` fits a slab, two parallel
    faces ``|n.(x - c) | = t/2``: both faces of a board traced by two fingers give one
    plane through the mid-surface and its thickness (points off both faces by more than
    three robust standard deviations, such as a board's rim, are left out of the faces'
    fit after a first pass, but count for the extent). ``"auto"`` keeps the slab only when
    it cuts the RMS of the one-face fit to under 0.3 times and both faces cover the same
    region (their in-plane footprints overlap: a curved strip, whose middle and edges
    would make two "faces", does not pass).

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        At least 3 points, not collinear.
    loss, f_scale
        As in :func:`fit_sphere`.
    two_sided : bool or "auto"
    solver : {"scipy", "fast"}
        As in :func:`fit_sphere`.
    gate : float, optional
        For trial fits: return ``None`` when the (one- or two-faced) fit's robust residual
        scale exceeds ``gate`` metres.
    min_area : bool
        Orient the extent rectangle as the minimum-area rectangle around the projected
        points (else along their principal axes: cheaper, for trial fits).

    Returns
    -------
    Primitive or None
        ``type="plane"``, ``center`` (centre of the extent rectangle, on the mid-surface),
        ``normal`` (unit), ``extent`` ``(w, d)`` (sides of the rectangle around the
        projected points, ``w >= d``), ``thickness``, ``frame``
        ``[e1, e2, normal]``, ``rms``, ``std_errors`` with ``normal_deg``, ``offset`` and
        ``center`` (metres).

    Raises
    ------
    InputError
        Fewer than 3 points (4 for a slab), NaN, identical or collinear points, bad loss.
    """
    _check_loss(loss, f_scale, solver)
    if two_sided not in (True, False, "auto"):
        raise InputError(f"two_sided must be true, false or 'auto', got {two_sided!r}")
    if two_sided == "auto":
        one = fit_plane(
            points, loss=loss, f_scale=f_scale, two_sided=False, solver=solver, min_area=min_area
        )
        x = np.asarray(points, dtype=np.float64)
        # Two faces only where each side of the one-face fit is flat (far flatter than the
        # whole) and both sides cover the same region (checked first: cheaper than a slab).
        if one.n_points >= 8 and _sides_flat(x, one) and _faces_overlap(x, one):
            two = fit_plane(
                points, loss=loss, f_scale=f_scale, two_sided=True, solver=solver, min_area=min_area
            )
            if two.rms < 0.3 * one.rms and _faces_overlap(x, two):
                one = two
        if gate is not None and robust_scale(one.residuals(x, bounded=False)) > gate:
            return None
        return one
    x, _ = _check_spread(points, 4 if two_sided else 3, "plane", need=2)
    c0 = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - c0, full_matrices=False)
    n0 = vt[2]
    e1, e2 = vt[0], vt[1]

    faces = x  # the points the faces are fitted to

    def fun(t):
        return _plane_residual_jac(faces, t, c0, n0, e1, e2, bool(two_sided))

    if two_sided:
        theta0 = np.array([0.0, 0.0, 0.0, float(np.mean(np.abs((x - c0) @ n0)))])
    else:
        theta0 = np.zeros(3)
    if loss == "linear" and not two_sided:
        theta, f = theta0, 1.0  # PCA is the exact least-squares plane
    else:
        theta, f = _solve(fun, theta0, loss, f_scale, solver=solver)
        if two_sided:
            # Points off both faces by more than 3 robust standard deviations (a board's
            # rim, between the faces) are left out of the faces' fit; they still count for
            # the extent.
            r0 = fun(theta)[0]
            keep = np.abs(r0) <= 3.0 * robust_scale(r0)
            if 4 <= keep.sum() < len(x):
                faces = x[keep]
                theta, f = _solve(fun, theta, loss, f_scale, solver=solver)
    g = n0 + theta[0] * e1 + theta[1] * e2
    n = g / np.linalg.norm(g)
    offset_point = c0 + n * theta[2]
    half = abs(float(theta[3])) if two_sided else 0.0
    # Re-centre for the standard errors: theta = 0 at the solution.
    f1 = e1 - (e1 @ n) * n
    f1 /= np.linalg.norm(f1)
    f2 = _cross(n, f1)
    theta_hat = np.array([0.0, 0.0, 0.0, half]) if two_sided else np.zeros(3)
    r, jac = _plane_residual_jac(faces, theta_hat, offset_point, n, f1, f2, bool(two_sided))
    cov = _covariance(jac, r, _irls_weights(r, loss, f), skip=solver == "fast")
    # Extent: the minimum-area rectangle around the points projected on the plane (its
    # sides follow a traced board's edges, where principal axes of an uneven trace need
    # not), robust to a few stray points (the extreme 0.25 % on each side are left out).
    y = x - offset_point
    u, v = y @ f1, y @ f2
    angle = _min_area_angle(np.column_stack([u, v])) if min_area else 0.0
    if angle:
        c, sn = np.cos(angle), np.sin(angle)
        f1, f2 = c * f1 + sn * f2, -sn * f1 + c * f2
        u, v = y @ f1, y @ f2
    (u0, u1), (v0, v1) = (
        (_trimmed_range(u), _trimmed_range(v))
        if min_area
        else ((u.min(), u.max()), (v.min(), v.max()))
    )
    w_rng, d_rng = float(u1 - u0), float(v1 - v0)
    if d_rng > w_rng:  # first in-plane axis along the larger extent (frame stays right-handed)
        f1, f2, w_rng, d_rng = f2, -f1, d_rng, w_rng
        (u0, u1), (v0, v1) = (v0, v1), (-u1, -u0)
    center = offset_point + f1 * 0.5 * (u0 + u1) + f2 * 0.5 * (v0 + v1)
    nc = _canonical(n)
    if nc @ n < 0:  # keep the frame right-handed after flipping the normal
        f2 = -f2
    frame = np.column_stack([f1, f2, nc])
    if gate is not None and robust_scale(r) > gate:
        return None
    return Primitive(
        type="plane",
        center=center,
        normal=nc,
        extent=(w_rng, d_rng),
        thickness=2.0 * half,
        frame=frame,
        rms=float(np.sqrt(np.mean(r * r))),
        n_points=len(x),
        std_errors={
            "normal_deg": float(np.degrees(np.sqrt(cov[0, 0] + cov[1, 1]))),
            "offset": float(np.sqrt(cov[2, 2])),
            "center": float(np.sqrt(cov[2, 2])),
        },
    )


_TRIM = 0.0025  # share of stray points left out at each side of a plane's extent


def _trimmed_range(t: np.ndarray, trim: float = _TRIM) -> tuple[float, float]:
    """The range of ``t`` without the ``trim`` share of values at each end."""
    k = int(trim * len(t))
    if k == 0:
        return float(t.min()), float(t.max())
    part = np.partition(t, (k, len(t) - 1 - k))
    return float(part[k]), float(part[len(t) - 1 - k])


def _min_area_angle(uv: np.ndarray, trim: float = _TRIM) -> float:
    """Rotation (radians) of the in-plane axes that gives the minimum-area rectangle of
    2-D points, leaving out the ``trim`` share at each side (written by hand: a search
    over 1-degree steps in [0, 90) refined to 0.05 degree, robust to stray points that
    would tilt the exact rotating-calipers rectangle)."""
    k = int(trim * len(uv))

    def areas(angles: np.ndarray) -> np.ndarray:
        c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
        a = uv[:, 0] * c + uv[:, 1] * s
        b = -uv[:, 0] * s + uv[:, 1] * c
        if k:
            lo, hi = k, uv.shape[0] - 1 - k
            pa, pb = np.partition(a, (lo, hi), axis=1), np.partition(b, (lo, hi), axis=1)
            return (pa[:, hi] - pa[:, lo]) * (pb[:, hi] - pb[:, lo])
        return np.ptp(a, axis=1) * np.ptp(b, axis=1)

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    best = coarse[int(np.argmin(areas(coarse)))]
    fine = best + np.radians(np.arange(-1.0, 1.0001, 0.05))
    return float(np.mod(fine[int(np.argmin(areas(fine)))], np.pi / 2))


def _sides_flat(x: np.ndarray, plane: Primitive, ratio: float = 0.3) -> bool:
    """Whether the points on each side of ``plane`` lie on planes parallel to it, each with
    less than ``ratio`` times the plane's RMS residual (two faces of a slab)."""
    side = ((x - plane.center) @ plane.normal) >= 0
    for part in (x[side], x[~side]):
        if len(part) < 4:
            return False
        s, vt = np.linalg.svd(part - part.mean(axis=0), full_matrices=False)[1:]
        if s[2] / np.sqrt(len(part)) >= ratio * plane.rms or abs(vt[2] @ plane.normal) < 0.95:
            return False
    return True


def _faces_overlap(
    x: np.ndarray, slab: Primitive, min_iou: float = 0.25, n_cells: int = 10
) -> bool:
    """Whether the two faces of a slab fit (or the two sides of a plane) cover the same
    in-plane region.

    The points of each face (sign of ``n.(x - c)``) are binned on an in-plane grid of
    ``n_cells`` cells along the larger extent; the faces overlap when the intersection
    over union of their occupied cells is at least ``min_iou``.
    """
    y = x - slab.center
    side = (y @ slab.normal) >= 0
    if side.sum() < 3 or (~side).sum() < 3:
        return False
    cell = max(slab.extent[0], 1e-12) / n_cells
    iu = np.floor((y @ slab.frame[:, 0]) / cell).astype(np.int64)
    iv = np.floor((y @ slab.frame[:, 1]) / cell).astype(np.int64)
    key = (iu + 4 * n_cells) * (16 * n_cells) + (iv + 4 * n_cells)
    a, b = np.unique(key[side]), np.unique(key[~side])
    union = len(np.union1d(a, b))
    return union > 0 and len(np.intersect1d(a, b, assume_unique=True)) / union >= min_iou


_FITTERS: dict[str, Callable[..., Primitive]] = {
    "sphere": fit_sphere,
    "cylinder": fit_cylinder,
    "plane": fit_plane,
}


def fit_primitive(points: np.typing.ArrayLike, shape: str, **kwargs) -> Primitive:
    """Dispatch to :func:`fit_sphere`, :func:`fit_cylinder` or :func:`fit_plane` by name."""
    try:
        fitter = _FITTERS[shape]
    except KeyError:
        raise InputError(
            f"unknown primitive {shape!r}: expected one of {', '.join(_FITTERS)}"
        ) from None
    return fitter(points, **kwargs)


# --------------------------------------------------------------------------- cone
def _cone_residual_jac(x, theta, p0, d0, e1, e2):
    """Orthogonal distance to a cone ``radius(t) = r0 + k t`` along the axis, and its
    Jacobian (written by hand: only used to tell a frustum from a cylinder).

    ``theta = (a, b, u, v, r0, k)``: axis ``d = (d0 + a e1 + b e2)/|.|``, axis point
    ``p = p0 + u e1 + v e2``.
    """
    a, b, u, v, r0, k = theta
    gn, d, t, w, rho = _axis_coordinates(x, a, b, u, v, p0, d0, e1, e2)
    c = 1.0 / np.sqrt(1.0 + k * k)
    q = rho - r0 - k * t
    we1, we2 = w @ e1, w @ e2
    jac = np.empty((len(x), 6))
    jac[:, 0] = c * (-(t / rho) - k) * we1 / gn
    jac[:, 1] = c * (-(t / rho) - k) * we2 / gn
    jac[:, 2] = c * (-we1 / rho + k * (e1 @ d))
    jac[:, 3] = c * (-we2 / rho + k * (e2 @ d))
    jac[:, 4] = -c
    jac[:, 5] = -c * (t + q * k * c * c)
    return q * c, jac


def fit_cone(points: np.typing.ArrayLike, cylinder: Primitive) -> tuple[float, float]:
    """Fit a cone (a frustum: radius linear along the axis) to points, from a cylinder fit.

    Used to tell a bottle's conical shoulder from a cylinder: 20 Levenberg-Marquardt steps
    of the orthogonal distances, started from ``cylinder`` (half-angle 0).

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
    cylinder : Primitive
        A cylinder fitted to the same points (start: its axis, centre and radius).

    Returns
    -------
    scale : float
        :func:`robust_scale` of the cone's residuals, metres.
    half_angle_deg : float
        Signed half-angle of the cone, degrees.
    """
    x = np.asarray(points, dtype=np.float64)
    cyl = cylinder
    d0 = cyl.axis
    e1, e2 = _basis(d0)
    p0 = cyl.center
    theta = _levenberg_marquardt(
        lambda t: _cone_residual_jac(x, t, p0, d0, e1, e2),
        np.array([0.0, 0.0, 0.0, 0.0, cyl.radius, 0.0]),
        max_iter=20,
    )
    r = _cone_residual_jac(x, theta, p0, d0, e1, e2)[0]
    return robust_scale(r), float(np.degrees(np.arctan(theta[5])))
