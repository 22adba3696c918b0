"""Shape retrieval from a point set: the paper's method end to end, with whole primitives.

:func:`retrieve_shapes` runs, on an array of points (metres):

1. the MDL Gaussian mixture (:class:`~pointshape.segmentation.MDLGaussianMixture`,
   Bouman's order selection from ``k0`` components down);
2. outlier removal from the mixture (:func:`~pointshape.segmentation.outliers.mixture_outliers`:
   approach and retreat paths, lift-offs);
3. merging of the over-segmented components into whole spheres, cylinders and planes,
   refined by geometric least squares (:class:`~pointshape.primitives.merge.PrimitiveMerger`);
4. for each primitive, the Bayes classifier's posterior (paper IV-A, eq. 6) and the
   covariance matching of the paper's IV-B (rotation, Euler angles, scale and Förstner
   distances to the ideal sphere, cylinder and plane covariances).

The primitive's ``type`` is the geometric one (the shape whose least-squares fit explains
the points best by BIC); the classifier's posterior is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pointshape.cloud import check_points
from pointshape.errors import InputError
from pointshape.primitives.merge import PrimitiveMerger
from pointshape.primitives.model import Primitive

#: Fewest points :func:`retrieve_shapes` accepts.
MIN_RETRIEVAL_POINTS = 10


@dataclass
class ShapeRetrieval:
    """What :func:`retrieve_shapes` found.

    Attributes
    ----------
    primitives : list of Primitive
        Whole primitives, largest first.
    labels_ : ndarray of int, shape (n_points,)
        Index into ``primitives`` of each point; -1 for outliers and for points no
        primitive explains.
    outlier_mask : ndarray of bool, shape (n_points,)
        Points the mixture marked as outliers.
    component_labels : ndarray of int, shape (n_points,)
        GMM component of each point (-1 for outliers).
    gmm : MDLGaussianMixture
        The fitted mixture.
    noise : float
        Noise level (metres) the merge used.
    merger : PrimitiveMerger
        The fitted merger (``merges_``, ``rejected_``, ``groups_`` tell how it decided).
    second_pass : dict or None
        With ``passes=2``: points, components, primitives, merges and rejections of the
        second pass (None when it did not run).
    """

    primitives: list[Primitive]
    labels_: np.ndarray
    outlier_mask: np.ndarray
    component_labels: np.ndarray
    gmm: Any
    noise: float
    merger: PrimitiveMerger | None = None
    timings: dict[str, float] = field(default_factory=dict)
    second_pass: dict[str, Any] | None = None

    @property
    def n_points(self) -> int:
        return int(self.labels_.shape[0])

    @property
    def n_outliers(self) -> int:
        return int(self.outlier_mask.sum())

    @property
    def n_unexplained(self) -> int:
        """Inliers that no primitive explains (for example a bottle's shoulder)."""
        return int(((self.labels_ < 0) & ~self.outlier_mask).sum())

    def to_json(self) -> dict[str, Any]:
        """Counts and primitives as plain JSON (the body of ``result.json``'s shape part)."""
        return {
            "n_points": self.n_points,
            "n_outliers": self.n_outliers,
            "n_unexplained": self.n_unexplained,
            "n_components": int(self.gmm.n_components_) if self.gmm is not None else 0,
            "noise_m": float(self.noise),
            "primitives": [p.to_json() for p in self.primitives],
        }


def _check_input(points: np.typing.ArrayLike) -> np.ndarray:
    x = check_points(points, min_points=MIN_RETRIEVAL_POINTS, name="points")
    s = np.linalg.svd(x - x.mean(axis=0), compute_uv=False)
    if s[0] <= 1e-12 * max(1.0, float(np.abs(x).max())):
        raise InputError(f"Cannot retrieve shapes: all {len(x)} points are identical")
    if s[1] <= 1e-7 * s[0]:
        raise InputError(
            f"Cannot retrieve shapes: the {len(x)} points are collinear "
            "(no sphere, cylinder or plane)"
        )
    return x


#: Where the covariance matching of a primitive starts (``retrieve_shapes(matching=...)``).
MATCHING_STARTS = ("fitted", "eigen")


def _fitted_start(prim: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """The primitive's frame as a proper rotation, and its scales (r, r, h) / (a, b, 0)."""
    R = np.array(prim.frame, dtype=np.float64)
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    if prim.type == "cylinder":
        scale = np.array([prim.radius, prim.radius, max(prim.height or 0.0, 1e-9)])
    elif prim.type == "plane" and prim.extent is not None:
        scale = np.array([max(prim.extent[0], 1e-9), max(prim.extent[1], 1e-9), 0.0])
    else:
        scale = np.full(3, max(prim.radius or 1.0, 1e-9))
    return R, scale


def _posterior_note(prim: Primitive, posterior: dict[str, float]) -> list[str]:
    """Why ``type`` and the classifier's most probable class differ, when they do."""
    if not posterior:
        return []
    top = max(posterior, key=posterior.get)
    if top == prim.type:
        return []
    return [
        f"posterior prefers {top} ({posterior[top]:.3f} vs {posterior.get(prim.type, 0.0):.3f}"
        f" for {prim.type}): the classifier sees only the covariance of these points (paper "
        "IV-A), which for a partial view of a surface (one side of a cylinder, a patch) looks "
        f"like another shape; type is the least-squares fit that explains the points at the "
        f"noise level (rms {prim.rms * 1e3:.2f} mm)"
    ]


def describe_primitive(
    prim: Primitive, points: np.ndarray, classifier=None, matching: str = "fitted"
) -> Primitive:
    """Add the classifier posterior and the covariance matching to a fitted primitive.

    Parameters
    ----------
    prim : Primitive
        A geometric fit (type, centre, sizes).
    points : ndarray, shape (n_points, 3)
        Its points.
    classifier : ShapeClassifier, optional
        Gives ``posterior``; left empty when None or when the points cannot be classified.
    matching : {"fitted", "eigen"}
        Start of the covariance matching of the primitive's own type. ``"fitted"``
        (default): from the fitted frame and sizes, the axis (cylinder) or normal (plane)
        held and the angle about it matched, so ``rotation[:, 2]`` is the fitted axis and
        the Euler angles tell the same story as ``axis``. ``"eigen"``: the paper's
        eigenvector start with all three angles free (on partial views its third column
        can be tens of degrees from the least-squares axis).

    Returns
    -------
    Primitive
        With ``posterior``, ``distances`` (Förstner distances to the three ideal shapes, the
        paper's d_Psi, from the eigenvector start), ``rotation``, ``euler_zyx``, ``scale`` of
        the match to its own type, and ``notes`` (why type and posterior differ, if they do).
    """
    from pointshape.primitives.matching import match_all, match_covariance

    if matching not in MATCHING_STARTS:
        raise InputError(f"matching must be one of {MATCHING_STARTS}, got {matching!r}")
    posterior: dict[str, float] = {}
    if classifier is not None:
        try:
            post = classifier.predict_proba(points)
            posterior = {c: float(p) for c, p in zip(classifier.classes_, post, strict=True)}
        except InputError:
            posterior = {}
    notes = _posterior_note(prim, posterior)
    try:
        # population covariance, as the features and the ideal covariances (sum / N):
        # np.cov's N - 1 would inflate every scale by sqrt(N / (N - 1))
        cov = np.cov(points.T, bias=True)
        matches = match_all(cov)
        own = matches[prim.type]
        if matching == "fitted" and prim.type != "sphere":
            own = match_covariance(cov, prim.type, init=_fitted_start(prim), rotation="about_axis")
    except InputError:
        return replace(prim, posterior=posterior, notes=notes)
    return replace(
        prim,
        posterior=posterior,
        distances={k: float(m.distance) for k, m in matches.items()},
        rotation=np.asarray(own.rotation),
        euler_zyx=np.asarray(own.euler_zyx),
        scale=np.asarray(own.scale),
        notes=notes,
    )


def retrieve_shapes(
    points: np.typing.ArrayLike,
    *,
    k0: int = 20,
    features: str = "extended",
    outliers: bool | dict[str, Any] = True,
    merge: dict[str, Any] | None = None,
    classifier=None,
    random_state: int = 0,
    max_samples: int | None = 5000,
    matching: str = "fitted",
    passes: int = 2,
    min_unexplained: float = 0.1,
) -> ShapeRetrieval:
    """Retrieve whole spheres, cylinders and planes from a point set.

    Parameters
    ----------
    points : array-like, shape (n_points, 3)
        Points in metres (a grasp-exploration trace, or a downsampled scan).
    k0 : int
        Initial number of Gaussians of the MDL mixture (capped by the data size).
    features : {"paper", "extended"}
        Feature set of the Bayes classifier that gives each primitive's ``posterior``.
    outliers : bool or dict
        ``True``: the mixture's outlier rules with their defaults; a dict: keyword
        arguments of :func:`~pointshape.segmentation.outliers.mixture_outliers`;
        ``False``: keep every point.
    merge : dict, optional
        Parameters of :class:`~pointshape.primitives.merge.PrimitiveMerger` (``noise``,
        ``tol``, ``point_tol``, ``min_points``, ``min_fraction``, coverages, ...).
    classifier : ShapeClassifier, optional
        Default: ``ShapeClassifier.load_default(features)``.
    random_state : int
        Seed of every random step.
    max_samples : int or None
        The mixture is fitted to at most this many points (a seeded random subset in
        time order; every point then gets its component from one E-step), and the
        merge decides on at most ``merge["max_points"]`` (5,000 by default); the final
        least-squares fits use every point. ``None``: EM on all points.
    matching : {"fitted", "eigen"}
        Start of each primitive's covariance matching (:func:`describe_primitive`):
        the fitted frame with the axis held (default), or the paper's eigenvectors.
    passes : {1, 2}
        2 (default): when the inliers that no primitive explains after the merge are at
        least ``min_unexplained`` of the inliers, they get a mixture and a merge of their
        own (at the first pass's noise level) and their primitives are added (a scene
        whose table takes most components: PCL's carton-and-bottle scan). 1: one pass.
    min_unexplained : float
        Share of the inliers left unexplained by the first pass from which the second
        runs (0.1: PCL's carton-and-bottle scene leaves 16 %, its mug scene and
        ``caixa.ply`` 5 %, where a second pass only adds small patches).

    Returns
    -------
    ShapeRetrieval

    Raises
    ------
    InputError
        Fewer than 10 points, NaN or inf, all points identical, collinear points, bad
        parameters. A point set in which no primitive is found at the noise level returns
        an empty ``primitives`` list ("cannot classify"), not an error.

    Examples
    --------
    >>> import numpy as np
    >>> from pointshape.primitives import retrieve_shapes
    >>> rng = np.random.default_rng(0)
    >>> d = rng.normal(size=(800, 3))
    >>> ball = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
    >>> res = retrieve_shapes(ball + rng.normal(0, 3e-4, ball.shape))
    >>> [(p.type, round(p.radius, 3)) for p in res.primitives]
    [('sphere', 0.05)]
    """
    import time

    from pointshape.primitives.classifier import ShapeClassifier
    from pointshape.segmentation.mdl_gmm import MDLGaussianMixture
    from pointshape.segmentation.outliers import mixture_outliers

    x = _check_input(points)
    if matching not in MATCHING_STARTS:
        raise InputError(f"matching must be one of {MATCHING_STARTS}, got {matching!r}")
    if passes not in (1, 2) or isinstance(passes, bool):
        raise InputError(f"passes must be 1 or 2, got {passes!r}")
    if not 0 <= min_unexplained <= 1:
        raise InputError(f"min_unexplained must be in [0, 1], got {min_unexplained!r}")
    if not isinstance(outliers, bool | dict):
        raise InputError(
            f"outliers must be true, false or a dict of rule parameters, got {outliers!r}"
        )
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    gmm = MDLGaussianMixture(k0=k0, random_state=random_state, max_samples=max_samples).fit(x)
    t1 = time.perf_counter()
    timings["gmm"] = t1 - t0
    if outliers is False:
        mask = np.zeros(len(x), dtype=bool)
    else:
        kwargs = outliers if isinstance(outliers, dict) else {}
        try:
            mask = np.asarray(
                mixture_outliers(gmm, x, responsibilities=gmm.responsibilities_, **kwargs),
                dtype=bool,
            )
        except TypeError as exc:
            raise InputError(f"outliers: {exc}") from None
    comp = np.where(mask, -1, np.asarray(gmm.labels_, dtype=np.int64))
    t2 = time.perf_counter()
    timings["outliers"] = t2 - t1
    try:
        merger = PrimitiveMerger(random_state=random_state, **(merge or {}))
    except TypeError as exc:
        raise InputError(f"merge: {exc}") from None
    merger.fit(x, comp)
    t3 = time.perf_counter()
    timings["merge"] = t3 - t2
    found = list(merger.primitives_)
    labels = merger.labels_.copy()
    second = None
    if passes == 2:
        second = _second_pass(
            x, labels, mask, comp, merger, k0, max_samples, merge, random_state, min_unexplained
        )
        if second is not None:
            sub_index, sub_merger, sub_gmm = second
            sub_labels = sub_merger.labels_
            labels[sub_index[sub_labels >= 0]] = sub_labels[sub_labels >= 0] + len(found)
            k_first = int(comp.max()) + 1 if (comp >= 0).any() else 0
            sub_comp = np.asarray(sub_gmm.labels_, dtype=np.int64)
            comp = comp.copy()
            comp[sub_index] = sub_comp + k_first
            found += [
                replace(p, components=[c + k_first for c in p.components])
                for p in sub_merger.primitives_
            ]
            # largest first over both passes
            order = sorted(range(len(found)), key=lambda i: -found[i].n_points)
            remap = np.full(len(found) + 1, -1, dtype=np.int64)
            remap[order] = np.arange(len(found))
            found = [found[i] for i in order]
            labels = remap[labels]
        timings["second_pass"] = time.perf_counter() - t3
    t4 = time.perf_counter()
    clf = classifier if classifier is not None else ShapeClassifier.load_default(features)
    prims = [describe_primitive(p, x[labels == i], clf, matching) for i, p in enumerate(found)]
    timings["describe"] = time.perf_counter() - t4
    return ShapeRetrieval(
        primitives=prims,
        labels_=labels,
        outlier_mask=mask,
        component_labels=comp,
        gmm=gmm,
        noise=merger.noise_,
        merger=merger,
        timings=timings,
        second_pass=None
        if second is None
        else {
            "n_points": int(len(second[0])),
            "n_components": int(second[2].n_components_),
            "n_primitives": len(second[1].primitives_),
            "merges": [
                {"components": m["components"], "shape": m["shape"]} for m in second[1].merges_
            ],
            "rejected": second[1].rejected_,
            "grown": second[1].grown_,
        },
    )


def _second_pass(
    x, labels, mask, comp, merger, k0, max_samples, merge, random_state, min_unexplained=0.0
):
    """Mixture and merge again on the inliers no primitive explains (a scene whose table
    took most components leaves the objects on it to a few, which span several surfaces).

    Returns (their indices, the second merger, the second mixture), or None when too few
    points are left: fewer than 100, than ``min_fraction`` or than ``min_unexplained`` of
    the inliers.
    """
    from pointshape.segmentation.mdl_gmm import MDLGaussianMixture, min_samples_for

    rest = np.flatnonzero((labels < 0) & ~mask & (comp >= 0))
    n_inliers = int((comp >= 0).sum())
    low = max(100, min_samples_for(2, 3), max(merger.min_fraction, min_unexplained) * n_inliers)
    if len(rest) < low:
        return None
    gmm = MDLGaussianMixture(k0=k0, random_state=random_state, max_samples=max_samples)
    gmm.fit(x[rest])
    params = dict(merge or {})
    params.setdefault("noise", merger.noise_)  # the scene's noise level, not the leftovers'
    # the smallest primitive is a share of the scene's inliers, not of the leftovers
    params["min_points"] = merger._min_count(comp)
    params["min_fraction"] = 0.0
    sub = PrimitiveMerger(random_state=random_state, **params)
    sub.fit(x[rest], np.asarray(gmm.labels_, dtype=np.int64))
    return rest, sub, gmm
