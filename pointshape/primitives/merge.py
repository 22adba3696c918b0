"""Whole primitives from over-segmented mixtures: merge neighbouring components, then refine.

Bouman's MDL splits a traced surface into patches (a cylinder into several
Gaussians, a sphere into up to about nine). :class:`PrimitiveMerger` turns the
patches back into whole spheres, cylinders and planes. "Fits at the noise
level" below means: the robust scale ``1.4826 median |r|`` of the distances
``r`` to the (bounded) surface is at most ``tau = tol * noise_``; robust, because
the mixture's outlier rules leave some lift-off and approach points inside the
surface components.

1. **Noise level.** Every component gets a local quadric height field, a sphere
   and a plane (and a cylinder, when those fit it 1.5 times worse than the lower
   quartile of components: a ring around a cylinder); ``noise_`` is the median over
   components of the best robust scale (or the ``noise`` given), floored at
   ``noise_floor``.
2. **Adjacency.** Two components are neighbours when at least ``min_shared``
   edges of the k-nearest-neighbour graph of the points join them.
3. **Greedy agglomeration.** Neighbouring pairs are tried best first (by how well
   either part's models already explain the other part; a pair is rejected without a
   fit when a well-determined curved group's model does not explain the other part at
   all, unless both parts are sphere-fitted patches: then their union is tried as one
   cylinder, accepted when it also fits each part within 1.5 times the larger of the
   noise level and that part's own sphere). A merge is accepted when one shape, fitted
   to the union, fits the union *and each part* at the noise level; the union's shape is
   chosen by BIC, ``n log(scale^2) + p log n``. Rejections are remembered until one
   side has grown by half; the loop ends when no pair is accepted.
4. **Primitives.** Each group takes the best shape by BIC that fits it at the noise
   level and, for spheres and cylinders, whose surface its points go round enough of
   (``min_sphere_coverage``, ``min_cylinder_coverage``); it must hold at least
   ``min_points`` points and ``min_fraction`` of the inliers. A group that a cone
   fits clearly better (BIC lower by 10, half-angle at least ``reject_cones_deg``)
   is no primitive: a bottle's conical shoulder, whose patches a small sphere,
   cylinder or plane fits almost at the noise level.
5. **Refinement.** Every inlier is assigned to the primitive whose surface is
   nearest, if within ``point_tol * noise_`` (distances to the bounded surfaces,
   a cylinder's extended by half its height so that it can grow along its surface);
   the extent of each primitive is then trimmed at gaps (an approach path crossing
   the surface's extension far away does not stretch it); a small primitive that a
   larger one, refitted to both, explains too is dropped (a strip of a board's rim);
   each primitive is refitted by geometric least squares on its own points (plain,
   then the robust ``loss`` in the last of ``n_refine`` rounds). Primitives left
   with too few points are dropped, and so is a cylinder whose radius does not hold
   along its axis (``max_radius_change``, :func:`cylinder_profile`: a jug's side), and a
   sphere or cylinder most of whose points lie on larger primitives (``max_on_larger``:
   a box's rounded edge between two faces). A sphere or cylinder that passes is grown:
   refitted over the unexplained points near it, and kept so when that explains them
   better (``grow``: a cylinder seeded on one arc of a wall takes the other arc).

The paper's result comes out this way: the wine bottle's body and neck are two
cylinders; the shoulder's points are absorbed by them near the joins or left
unexplained (label -1).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from pointshape.cloud import check_points
from pointshape.errors import InputError
from pointshape.primitives.fitting import (
    LOSSES,
    N_PARAMS,
    bic,
    fit_cone,
    fit_cylinder,
    fit_plane,
    fit_sphere,
    robust_scale,
)
from pointshape.primitives.model import SHAPES, Primitive


@dataclass(frozen=True)
class Bound:
    """Allowed values of one numeric parameter: ``lo < v`` (``lo <= v`` when ``lo_closed``),
    ``v <= hi``, an integer when ``integer``, None allowed when ``optional``."""

    lo: float
    hi: float | None = None
    lo_closed: bool = True
    hi_open: bool = False
    integer: bool = False
    optional: bool = False

    def text(self) -> str:
        kind = "an integer" if self.integer else "a number"
        lo = f"{'>=' if self.lo_closed else '>'} {self.lo:g}"
        hi = "" if self.hi is None else f" and {'<' if self.hi_open else '<='} {self.hi:g}"
        return f"{kind} {lo}{hi}" + (" or None" if self.optional else "")

    def check(self, name: str, v) -> None:
        if v is None and self.optional:
            return
        ok = isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
        ok = ok and bool(np.isfinite(v)) and (not self.integer or int(v) == v)
        ok = ok and (v >= self.lo if self.lo_closed else v > self.lo)
        if ok and self.hi is not None:
            ok = v < self.hi if self.hi_open else v <= self.hi
        if not ok:
            raise InputError(f"{name} must be {self.text()}, got {v!r}")


#: The bounds of :class:`PrimitiveMerger`'s numeric parameters, written once: the merger
#: checks them, and the pipeline step's ``merge:`` block is validated by the merger itself.
PARAMETER_BOUNDS: dict[str, Bound] = {
    "noise": Bound(0, 1, lo_closed=False, optional=True),
    "noise_floor": Bound(0, 1, lo_closed=False),
    "tol": Bound(0, 100, lo_closed=False),
    "point_tol": Bound(0, 100, lo_closed=False),
    "min_points": Bound(6, 1_000_000, integer=True),
    "min_fraction": Bound(0, 1, hi_open=True),
    "min_sphere_coverage": Bound(0, 1, hi_open=True),
    "min_cylinder_coverage": Bound(0, 1, hi_open=True),
    "reject_cones_deg": Bound(0, 90, lo_closed=False, optional=True),
    "max_radius_change": Bound(0, 10, lo_closed=False, optional=True),
    "max_on_larger": Bound(0, 1, optional=True),
    "n_neighbors": Bound(1, 100, integer=True),
    "min_shared": Bound(1, 10_000, integer=True),
    "max_fit_points": Bound(20, 1_000_000, integer=True),
    "max_points": Bound(100, integer=True, optional=True),
    "n_directions": Bound(1, 10_000, integer=True),
    "n_refine": Bound(1, 10, integer=True),
}


@dataclass
class _Fit:
    prim: Primitive
    scale: float  # robust scale of the bounded residuals of the points fitted
    bic: float


@dataclass
class _Group:
    index: np.ndarray  # point indices
    components: list[int]
    fits: dict[str, _Fit] = field(default_factory=dict)

    @property
    def best(self) -> _Fit | None:
        return min(self.fits.values(), key=lambda f: f.bic) if self.fits else None


class PrimitiveMerger:
    """Merge GMM components into whole primitives and refine them by least squares.

    Parameters
    ----------
    shapes : tuple of str
        Shapes to consider, from ``("sphere", "cylinder", "plane")``.
    noise : float or None
        Noise level (standard deviation of the point-to-surface distances, metres);
        ``None`` estimates it from the components (see the module docstring).
    noise_floor : float
        Lowest noise level used, metres (keeps thresholds sane on noise-free data).
    tol : float
        A shape fits points at the noise level when the robust scale of their distances
        is at most ``tol * noise``.
    point_tol : float
        A point belongs to a primitive when its distance is at most ``point_tol * noise``.
    min_points : int
        Fewest points of a primitive.
    min_fraction : float
        Fewest points of a primitive as a fraction of the inliers.
    min_sphere_coverage : float
        Fraction of a sphere's directions (72 equal-area cells) its points must reach.
    min_cylinder_coverage : float
        Fraction of the turn around a cylinder's axis (36 sectors) its points must reach.
    max_radius_change : float or None
        A cylinder's radius must hold along its axis: its points are cut into five slices
        of equal count along the axis, each slice gets a circle of its own (centre and
        radius free, :func:`cylinder_profile`), and the median over slices of
        ``|r_slice - r| / r`` must be at most this (half of the height has the cylinder's
        radius). A detergent jug's rounded side, which a tilted cylinder fits almost at
        the noise level, has slice radii of 31-81 mm against its cylinder's 85 mm. The
        radii must also span at most 3.5 times this (0.35 of the radius at the default):
        one slice may be off (a bottle's curled base), not a trend. A slice's circle
        centre must also lie within this share of the radius from the axis (a mug
        handle's bent tube leaves it). A slice counts as off only beyond three of its
        standard errors. ``None`` skips the test.
    grow : bool
        After the final checks, refit each sphere and cylinder over the unexplained points
        near it, kept when that explains them better (:meth:`_grow`; a wall's second arc).
    max_on_larger : float or None
        A sphere or cylinder with more than this share of its final points within
        ``point_tol * noise_`` of larger primitives' surfaces is dropped: it is where they
        meet (a box's rounded edge), not a shape of its own. ``None`` skips the test.
    reject_cones_deg : float or None
        A group that a cone of at least this half-angle explains clearly better (BIC
        lower by 10) than its sphere, cylinder or plane is no primitive (a bottle's
        shoulder); ``None`` skips the test.
    n_neighbors : int
        k of the k-nearest-neighbour graph that decides which components touch.
    min_shared : int
        Fewest graph edges between two components for them to be neighbours.
    max_fit_points : int
        Unions larger than this are subsampled (seeded) for the trial fits.
    max_points : int or None
        With more points than this, the noise level, the agglomeration and the choice
        of shapes are decided on a seeded random subset of this size; the reassignment
        and the least-squares refits of step 5 always use every point (so their cost,
        and nothing else, grows with the number of points). ``None``: all points.
    n_directions : int
        Candidate axis directions searched by each trial cylinder fit.
    n_refine : int
        Rounds of point reassignment and refitting (at least 1; plain least squares, then
        the robust ``loss`` in the last round, which gives the standard errors).
    loss : str
        Robust loss of the final refits (see :func:`~pointshape.primitives.fitting.fit_sphere`).
    random_state : int
        Seed of the subsampling.

    Attributes
    ----------
    primitives_ : list of Primitive
        The whole primitives, refined, largest first, with ``components`` set.
    labels_ : ndarray of int, shape (n_points,)
        Primitive index of each point, -1 for outliers and unexplained points.
    noise_ : float
        Noise level used, metres.
    merges_ : list of dict
        Accepted merges in order: components of each side, shape, robust scale.
    groups_ : list of list of int
        Components of each group when the agglomeration stopped.
    rejected_ : list of dict
        Groups that did not make a primitive, with the reason.
    grown_ : list of dict
        Primitives that :meth:`_grow` replaced: components, points and radii (mm) before
        and after.
    n_evaluations_ : int
        Union fits tried.
    """

    def __init__(
        self,
        shapes: tuple[str, ...] = SHAPES,
        noise: float | None = None,
        noise_floor: float = 2e-4,
        tol: float = 3.0,
        point_tol: float = 4.0,
        min_points: int = 20,
        min_fraction: float = 0.06,
        min_sphere_coverage: float = 0.2,
        min_cylinder_coverage: float = 0.3,
        reject_cones_deg: float | None = 10.0,
        max_radius_change: float | None = 0.1,
        max_on_larger: float | None = 0.5,
        grow: bool = True,
        n_neighbors: int = 8,
        min_shared: int = 3,
        max_fit_points: int = 300,
        max_points: int | None = 5000,
        n_directions: int = 48,
        n_refine: int = 2,
        loss: str = "soft_l1",
        random_state: int = 0,
    ) -> None:
        self.shapes = shapes
        self.noise = noise
        self.noise_floor = noise_floor
        self.tol = tol
        self.point_tol = point_tol
        self.min_points = min_points
        self.min_fraction = min_fraction
        self.min_sphere_coverage = min_sphere_coverage
        self.min_cylinder_coverage = min_cylinder_coverage
        self.reject_cones_deg = reject_cones_deg
        self.max_radius_change = max_radius_change
        self.max_on_larger = max_on_larger
        self.grow = grow
        self.n_neighbors = n_neighbors
        self.min_shared = min_shared
        self.max_fit_points = max_fit_points
        self.max_points = max_points
        self.n_directions = n_directions
        self.n_refine = n_refine
        self.loss = loss
        self.random_state = random_state

    # ------------------------------------------------------------------ checks
    def _validate(self) -> None:
        shapes = tuple(self.shapes)
        bad = [s for s in shapes if s not in SHAPES]
        if bad or not shapes:
            raise InputError(f"shapes must be a non-empty subset of {SHAPES}, got {self.shapes!r}")
        if self.loss not in LOSSES:
            raise InputError(f"loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        for name, bound in PARAMETER_BOUNDS.items():
            bound.check(name, getattr(self, name))

    # ------------------------------------------------------------------ fitting
    def _subsample(self, index: np.ndarray) -> np.ndarray:
        if len(index) <= self.max_fit_points:
            return index
        return np.sort(self._rng.choice(index, self.max_fit_points, replace=False))

    def _fit(
        self,
        X: np.ndarray,
        index: np.ndarray,
        axis_hints: list[np.ndarray],
        shapes: tuple[str, ...] | None = None,
        gate: float | None = None,
        lazy: bool = False,
    ) -> dict[str, _Fit]:
        """Trial fits of ``shapes`` to ``X[index]`` (subsampled); a shape whose fit has a
        robust scale above ``gate`` metres is left out; ``lazy`` skips the cylinder when a
        plane or a sphere already fits at the noise level."""
        sub = X[self._subsample(index)]
        n = len(sub)
        fits: dict[str, _Fit] = {}
        order = [sh for sh in ("plane", "sphere", "cylinder") if sh in (shapes or self.shapes)]
        # The fitters' early gates are looser: concentration steps may still rescue a fit
        # that a strip of another surface spoils; the real gate is applied after them.
        early = None if gate is None else 2.0 * gate
        for shape in order:
            if (
                shape == "cylinder"
                and lazy
                and any(f.scale <= 1.5 * self.noise_ for f in fits.values())
            ):
                continue  # a plane or sphere fits at the noise: a cylinder cannot do better
            try:
                if shape == "sphere":
                    prim = fit_sphere(sub, solver="fast", gate=early)
                elif shape == "cylinder":
                    # a part's axis is a hint, scored with the searched directions
                    prim = fit_cylinder(
                        sub,
                        axis0=axis_hints[0] if axis_hints else None,
                        n_starts=1,
                        solver="fast",
                        gate=early,
                        n_directions=self.n_directions,
                    )
                else:
                    prim = fit_plane(
                        sub, two_sided="auto", solver="fast", gate=early, min_area=False
                    )
            except InputError:
                continue
            if prim is None:
                continue
            prim, r, scale = self._concentrate(sub, prim, gate)
            if prim is None:
                continue
            p = N_PARAMS[shape] + (1 if shape == "plane" and prim.thickness else 0)
            fits[shape] = _Fit(prim, scale, bic(n, scale, p, self.noise_floor_))
        return fits

    def _concentrate(
        self,
        sub: np.ndarray,
        prim: Primitive,
        gate: float | None,
        n_steps: int = 4,
        share: float = 0.55,
    ):
        """Make a least-squares trial fit robust to a strip of another surface inside it.

        When the fit is worse than the noise level and its residuals are heavy-tailed,
        refit on the ``share`` of points nearest the surface, a few times (concentration
        steps, as in least trimmed squares), then on those within ``max(3 scale,
        point_tol noise)``. A component that is 70 % neck and 30 % shoulder fits the neck.
        Returns the fit, its residuals on ``sub`` and their robust scale (the fit is None
        when it stays above ``gate``).
        """
        r = prim.residuals(sub)
        scale = robust_scale(r)
        heavy = float(np.sqrt(np.mean(r * r))) > 1.5 * scale
        if not heavy or scale <= 1.5 * self.noise_ or len(sub) < 20:
            return (prim if gate is None or scale <= gate else None), r, scale
        for step in range(n_steps + 1):
            a = np.abs(r)
            if step < n_steps:
                keep = a <= np.partition(a, int(share * len(a)))[int(share * len(a))]
            else:
                keep = a <= max(3.0 * scale, self.point_tol * self.noise_)
            if keep.sum() < 10:
                break
            try:
                q = _refit(sub[keep], prim, None)
            except InputError:
                break
            rq = q.residuals(sub)
            sq = robust_scale(rq)
            if sq > scale and step < n_steps:
                break
            prim, r, scale = q, rq, sq
        return (prim if gate is None or scale <= gate else None), r, scale

    def _confident(self, g: _Group, tau: float) -> bool:
        """A group merged from at least 3 components, or of at least 300 points, whose best
        model is a sphere or cylinder fitting it at the noise level: that model extrapolates
        to its surface. (Not a one-faced plane: the other face of a board is no part of it
        but merges with it into a slab.)"""
        best = g.best
        return (
            (len(g.components) >= 3 or len(g.index) >= 300)
            and best is not None
            and best.prim.type != "plane"
            and best.scale <= tau
        )

    def _both_curved(self, *groups: _Group) -> bool:
        """Every group's best trial model is a sphere, no cylinder was fitted to any, and
        cylinders are among the shapes: patches of one curved surface whose union a
        cylinder may explain though neither part's sphere explains the other. (Planes
        are left alone: a box's faces must not become a cylinder.)"""
        return "cylinder" in self.shapes and all(
            g.best is not None and g.best.prim.type == "sphere" and "cylinder" not in g.fits
            for g in groups
        )

    def _explains_parts(self, X: np.ndarray, ev, *groups: _Group, factor: float = 1.5) -> bool:
        """The union's model ``ev`` fits each part within ``factor`` times the larger of
        ``noise_`` and that part's own best trial fit: it explains the parts as well as
        their own models do. (Two arcs of PCL's Clorox bottle: 2.7 and 1.1 mm under the
        cylinder against 3.9 and 3.3 mm under their spheres; two sides of the carton across
        its edge: 7.3 and 6.7 mm against 1.1 and 1.6 mm: four faces are no cylinder.)"""
        prim = ev[2][ev[1]].prim
        for g in groups:
            own = g.best.scale if g.best is not None else np.inf
            if robust_scale(prim.residuals(X[g.index])) > factor * max(self.noise_, own):
                return False
        return True

    @staticmethod
    def _axis_hints(*groups: _Group) -> list[np.ndarray]:
        hints = []
        for g in sorted(groups, key=lambda g: -len(g.index)):
            f = g.fits.get("cylinder")
            if f is not None:
                hints.append(f.prim.axis)
        return hints

    # ------------------------------------------------------------------ main
    def fit(self, X: np.typing.ArrayLike, component_labels: np.typing.ArrayLike) -> PrimitiveMerger:
        """Merge the components of ``X`` into primitives.

        The steps of the module docstring, in order. With more than ``max_points``
        points, steps 1-4 (noise, adjacency, agglomeration, choice of shapes) decide on a
        seeded random subset of ``max_points`` points; step 5 (reassignment, trimming and
        the least-squares refits) uses every point.

        Parameters
        ----------
        X : array-like, shape (n_points, 3)
        component_labels : array-like of int, shape (n_points,)
            GMM component of each point; -1 marks outliers (ignored).

        Returns
        -------
        self
        """
        X, labels = self._check_fit_input(X, component_labels)
        self._rng = np.random.default_rng(self.random_state)
        self.noise_floor_ = float(self.noise_floor)
        self.noise_ = float(self.noise) if self.noise is not None else 0.0  # until estimated
        self.merges_: list[dict] = []
        self.rejected_: list[dict] = []
        self.grown_: list[dict] = []
        self.n_evaluations_ = 0
        sub = self._decision_subset(len(X))
        xs, ls = X[sub], labels[sub]
        groups = self._initial_groups(xs, ls)
        self.noise_ = self._estimate_noise(xs, groups)
        tau = self.tol * self.noise_
        groups = self._agglomerate(xs, ls, groups, tau)
        self.groups_ = sorted(sorted(g.components) for g in groups.values())
        prims = self._select_primitives(xs, groups, self._min_count(ls), tau)
        self._refine(X, labels, prims, self._min_count(labels))
        return self

    def _check_fit_input(self, X, component_labels) -> tuple[np.ndarray, np.ndarray]:
        self._validate()
        X = check_points(X, min_points=1)
        labels = np.asarray(component_labels)
        if labels.shape != (len(X),):
            raise InputError(
                f"Expected component_labels of shape ({len(X)},), got shape {labels.shape}"
            )
        return X, labels.astype(np.int64)

    def _decision_subset(self, n: int) -> np.ndarray | slice:
        """All points, or a seeded random subset of ``max_points`` (sorted) above that."""
        if self.max_points is None or n <= self.max_points:
            return slice(None)
        return np.sort(self._rng.choice(n, int(self.max_points), replace=False))

    def _min_count(self, labels: np.ndarray) -> int:
        """Fewest points of a primitive among these labelled points."""
        return max(self.min_points, int(np.ceil(self.min_fraction * int((labels >= 0).sum()))))

    def _initial_groups(self, X: np.ndarray, labels: np.ndarray) -> dict[int, _Group]:
        """One group per component, with sphere and plane trial fits."""
        shapes = tuple(self.shapes)
        groups: dict[int, _Group] = {}
        for c in (int(c) for c in np.unique(labels[labels >= 0])):
            idx = np.flatnonzero(labels == c)
            g = _Group(idx, [c])
            if len(idx) >= 6:
                # Cylinders are left to the unions and the final groups: on one patch a
                # sphere or a plane fits about as well, for far less work.
                g.fits = self._fit(
                    X,
                    idx,
                    [],
                    shapes=tuple(sh for sh in shapes if sh != "cylinder") or ("cylinder",),
                )
            groups[c] = g
        return groups

    def _estimate_noise(self, X: np.ndarray, groups: dict[int, _Group]) -> float:
        """Step 1: per component the best of a local quadric, a sphere and a plane;
        components those fit badly (rings around a cylinder) also get a cylinder."""
        best = {
            c: min([_quadric_scale(X[g.index])] + [f.scale for f in g.fits.values()])
            for c, g in groups.items()
            if len(g.index) >= 10
        }
        if best and "cylinder" in self.shapes:
            low = float(np.percentile(list(best.values()), 25))
            for c in [c for c, b in best.items() if b > 1.5 * low]:
                cyl = self._fit(X, groups[c].index, [], shapes=("cylinder",))
                groups[c].fits.update(cyl)
                best[c] = min([best[c]] + [f.scale for f in cyl.values()])
        if self.noise is not None:
            noise = float(self.noise)
        elif best:
            noise = float(np.median(list(best.values())))
        else:
            noise = self.noise_floor_
        return max(noise, self.noise_floor_)

    def _agglomerate(
        self, X: np.ndarray, labels: np.ndarray, groups: dict[int, _Group], tau: float
    ) -> dict[int, _Group]:
        """Steps 2-3: greedy merging of neighbouring groups, best first."""
        adjacency = self._adjacency(X, labels, labels >= 0)
        # A rejected pair is tried again only once one side has grown by half.
        rejected: dict[tuple[int, int], tuple[int, int]] = {}
        proxy: dict[tuple[int, int], float] = {}
        while True:
            order = []
            for key in adjacency:
                if key in rejected:
                    na, nb = rejected[key]
                    if (
                        len(groups[key[0]].index) < 1.5 * na
                        and len(groups[key[1]].index) < 1.5 * nb
                    ):
                        continue
                    del rejected[key]
                if key not in proxy:
                    proxy[key] = _transfer_scale(X, groups[key[0]], groups[key[1]])
                order.append((proxy[key], key))
            merged_pair = None
            for px, (a, b) in sorted(order):
                big, small = sorted((groups[a], groups[b]), key=lambda g: -len(g.index))
                if (
                    px > 5.0 * tau
                    and self._confident(big, tau)
                    and _one_way_scale(X, big, small) > 5.0 * tau
                ):
                    # a well-determined primitive whose model does not explain the other
                    # part at all (a bottle's body and a patch of its shoulder): no fit,
                    # unless both parts are curved patches (sphere-fitted) that one
                    # cylinder may explain (two arcs of a bottle's body; a cylinder is
                    # never tried on a component alone)
                    ev = None
                    if self._both_curved(big, small):
                        self.n_evaluations_ += 1
                        ev = self._evaluate(X, groups[a], groups[b], tau, shapes=("cylinder",))
                        if ev is not None and not self._explains_parts(X, ev, groups[a], groups[b]):
                            ev = None
                    if ev is None:
                        rejected[(a, b)] = (len(groups[a].index), len(groups[b].index))
                        continue
                    merged_pair = (a, b, ev)
                    break
                self.n_evaluations_ += 1
                ev = self._evaluate(X, groups[a], groups[b], tau)
                if ev is None:
                    rejected[(a, b)] = (len(groups[a].index), len(groups[b].index))
                    continue
                merged_pair = (a, b, ev)
                break
            if merged_pair is None:
                return groups
            a, b, (scale_u, shape, fits) = merged_pair
            ga, gb = groups[a], groups[b]
            self.merges_.append(
                {
                    "components": [sorted(ga.components), sorted(gb.components)],
                    "shape": shape,
                    "scale": scale_u,
                }
            )
            groups[a] = _Group(np.r_[ga.index, gb.index], ga.components + gb.components, fits)
            del groups[b]
            adjacency = {
                (min(p2, q2), max(p2, q2))
                for p2, q2 in ((a if p == b else p, a if q == b else q) for p, q in adjacency)
                if p2 != q2
            }
            rejected = {
                (a if p == b else p, a if q == b else q): v
                for (p, q), v in rejected.items()
                if p != q and (p, q) != (a, b)
            }
            rejected = {(min(k), max(k)): v for k, v in rejected.items() if k[0] != k[1]}
            proxy = {k: v for k, v in proxy.items() if a not in k and b not in k}

    def _select_primitives(
        self, X: np.ndarray, groups: dict[int, _Group], min_n: int, tau: float
    ) -> list[Primitive]:
        """Step 4: the groups that make primitives, each with its best shape by BIC that
        fits at the noise level and covers enough of its surface."""
        prims: list[Primitive] = []
        for g in groups.values():
            chosen, reasons = None, []
            if len(g.index) < min_n:
                reasons.append(f"{len(g.index)} points < {min_n}")
            else:
                missing = tuple(sh for sh in self.shapes if sh not in g.fits)
                if missing:
                    g.fits.update(
                        self._fit(X, g.index, self._axis_hints(g), shapes=missing, gate=4.0 * tau)
                    )
                # (a wavy depth scan of a wall may prefer a huge cylinder: coverage)
                for f in sorted(g.fits.values(), key=lambda f: f.bic):
                    if f.scale > tau:
                        reasons.append(
                            f"{f.prim.type} scale {f.scale * 1e3:.2f} mm > {tau * 1e3:.2f} mm"
                        )
                        continue
                    problem = self._coverage_problem(X[g.index], f.prim)
                    if problem:
                        reasons.append(problem)
                        continue
                    chosen = f
                    break
                if chosen is not None and self.reject_cones_deg is not None:
                    problem = self._cone_problem(X, g, chosen)
                    if problem:
                        reasons.append(problem)
                        chosen = None
            if chosen is None:
                self.rejected_.append(
                    {
                        "components": sorted(g.components),
                        "reason": "; ".join(reasons) or "no shape could be fitted",
                    }
                )
                continue
            prims.append(replace(chosen.prim, components=sorted(g.components)))
        prims.sort(key=lambda p: -p.n_points)
        return prims

    def _refine(
        self, X: np.ndarray, labels: np.ndarray, prims: list[Primitive], min_n: int
    ) -> None:
        """Step 5, on every point: reassignment, extent trimming and least-squares refits
        (plain, then the robust ``loss`` in the last round); sets ``primitives_`` and
        ``labels_``."""
        inlier = labels >= 0
        thr = self.point_tol * self.noise_
        for rnd in range(self.n_refine):
            if not prims:
                break
            last = rnd == self.n_refine - 1
            point_labels = self._assign(X, inlier, prims, thr)
            prims = self._drop_absorbed(X, prims, point_labels, thr)
            point_labels = self._assign(X, inlier, prims, thr)
            joined = self._join_arcs(X, prims, point_labels)
            if len(joined) < len(prims):
                prims = joined
                point_labels = self._assign(X, inlier, prims, thr)
            refit: list[Primitive] = []
            for i, p in enumerate(prims):
                idx = np.flatnonzero(point_labels == i)
                idx = idx[_trim_extent(X[idx], p, thr)]
                q = None
                if len(idx) >= min_n:
                    # the plain rounds only move the primitive to its points: a seeded subset
                    # is enough; the last (robust) refit uses every point
                    fit_idx = idx if last else self._at_most(idx)
                    try:
                        q = _refit(X[fit_idx], p, self.loss if last else None)
                    except InputError:
                        q = None
                if q is None:
                    self.rejected_.append(
                        {
                            "components": p.components,
                            "reason": f"kept {len(idx)} points after refits",
                        }
                    )
                    continue
                refit.append(replace(q, components=p.components))
            prims = refit
        point_labels = self._assign(X, inlier, prims, thr) if prims else np.full(len(X), -1)
        sizes = np.bincount(point_labels[point_labels >= 0], minlength=len(prims))
        final, kept = [], []
        for i, p in enumerate(prims):
            idx = np.flatnonzero(point_labels == i)
            keep = _trim_extent(X[idx], p, thr)
            point_labels[idx[~keep]] = -1
            idx = idx[keep]
            # Components: those whose points went mostly into this primitive.
            own = [c for c in p.components if np.mean(point_labels[labels == c] == i) >= 0.5]
            p = _axis_segment(p, X[idx])
            larger = [q for j, q in enumerate(prims) if sizes[j] > sizes[i]]
            problem = self._final_problem(X[idx], p, larger, thr) if len(idx) else None
            if problem:
                self.rejected_.append({"components": p.components, "reason": problem})
                point_labels[idx] = -1
                continue
            grown = self._grow(X, inlier & np.isin(point_labels, (-1, i)), p, idx, larger, thr)
            if grown is not None:
                point_labels[idx] = -1  # the grown fit may leave some of its old points
                p, idx = grown
                point_labels[idx] = i
            kept.append(i)
            r = p.residuals(X[idx])
            final.append(
                replace(
                    p,
                    components=sorted(own or p.components),
                    n_points=len(idx),
                    rms=float(np.sqrt(np.mean(r * r))) if len(idx) else p.rms,
                )
            )
        to_final = np.full(len(prims) + 1, -1, dtype=np.int64)  # -1 stays -1 (last entry)
        to_final[kept] = np.arange(len(kept))
        order = sorted(range(len(final)), key=lambda i: -final[i].n_points)  # largest first
        remap = np.full(len(final) + 1, -1, dtype=np.int64)
        remap[order] = np.arange(len(final))
        self.primitives_ = [final[i] for i in order]
        self.labels_ = remap[to_final[point_labels.astype(np.int64)]]

    def _join_arcs(
        self, X: np.ndarray, prims: list[Primitive], point_labels: np.ndarray
    ) -> list[Primitive]:
        """Join two spheres or two cylinders that one refit explains at the noise level.

        One view of a mug's wall can come out of the agglomeration as two arcs (its outer
        wall, and the part seen through the opening), each fitted alone with a biased radius
        (an arc leaves radius and centre nearly undetermined: 45.0 and 41.5 mm on PCL's mug,
        whose union fits 39.4 mm). A pair of like radii (within 15 %) and, for cylinders,
        axes (within 10 degrees) is refitted on the union (started from the
        larger); it replaces both when the robust scale of the union is at most
        ``tol * noise_``, that of each part at most ``tol`` times the larger of ``noise_``
        and the part's own fit, and the union covers enough of its surface. Pairs are tried
        largest first until none joins.
        """
        tau = self.tol * self.noise_
        prims = list(prims)
        labels = point_labels.copy()
        while True:
            sizes = {i: int((labels == i).sum()) for i in range(len(prims))}
            pairs = sorted(
                (
                    (i, j)
                    for i in range(len(prims))
                    for j in range(i + 1, len(prims))
                    if prims[i].type == prims[j].type and prims[i].type in ("sphere", "cylinder")
                ),
                key=lambda ij: -(sizes[ij[0]] + sizes[ij[1]]),
            )
            for i, j in pairs:
                big, small = (i, j) if sizes[i] >= sizes[j] else (j, i)
                idx_b, idx_s = np.flatnonzero(labels == big), np.flatnonzero(labels == small)
                if len(idx_s) < 6 or not _alike(prims[big], prims[small]):
                    continue
                union = np.r_[idx_b, idx_s]
                fit_idx = self._subsample(union) if len(union) > 4 * self.max_fit_points else union
                try:
                    q = _refit(X[fit_idx], prims[big], None)
                except InputError:
                    continue
                # each part at the noise level, the noise being the larger of the scene's
                # and the part's own fit (stereo noise grows with depth: a mug's wall is
                # noisier than the table that sets noise_)
                local_b = max(self.noise_, robust_scale(prims[big].residuals(X[idx_b])))
                local_s = max(self.noise_, robust_scale(prims[small].residuals(X[idx_s])))
                if (
                    robust_scale(q.residuals(X[idx_b])) > self.tol * local_b
                    or robust_scale(q.residuals(X[idx_s])) > self.tol * local_s
                    or robust_scale(q.residuals(X[union])) > tau
                    or self._coverage_problem(X[union], q)
                ):
                    continue
                self.merges_.append(
                    {
                        "components": [prims[big].components, prims[small].components],
                        "shape": q.type,
                        "scale": robust_scale(q.residuals(X[union])),
                        "step": "join arcs",
                    }
                )
                prims[big] = replace(
                    q, components=sorted(prims[big].components + prims[small].components)
                )
                labels[labels == small] = big
                keep = [k for k in range(len(prims)) if k != small]
                remap = np.full(len(prims) + 1, -1, dtype=np.int64)
                remap[keep] = np.arange(len(keep))
                labels = remap[labels]
                prims = [prims[k] for k in keep]
                break
            else:
                return prims

    def _drop_absorbed(
        self,
        X: np.ndarray,
        prims: list[Primitive],
        point_labels: np.ndarray,
        thr: float,
        share: float = 0.6,
    ) -> list[Primitive]:
        """Drop primitives (smallest first) that a larger one explains too.

        A larger primitive near most of a small one's points (within ``3 thr``) is refitted
        to both point sets; if that explains ``share`` of the small one's points and 90 %
        of its own within ``thr``, it replaces the two (for example a strip of a board's
        rim, which widens the board's box by the rim's own points).
        """
        prims = list(prims)
        alive = list(range(len(prims)))
        for i in sorted(alive, key=lambda i: prims[i].n_points):
            idx_i = np.flatnonzero(point_labels == i)
            if not len(idx_i):
                continue
            for j in sorted((j for j in alive if j != i), key=lambda j: -prims[j].n_points):
                if prims[j].n_points < prims[i].n_points:
                    continue
                if np.mean(np.abs(prims[j].residuals(X[idx_i])) <= 3 * thr) < share:
                    continue
                idx_j = np.flatnonzero(point_labels == j)
                try:
                    q = _refit(X[np.r_[idx_j, idx_i]], prims[j], None)
                except InputError:
                    continue
                if (
                    np.mean(np.abs(q.residuals(X[idx_i])) <= thr) >= share
                    and np.mean(np.abs(q.residuals(X[idx_j])) <= thr) >= 0.9
                ):
                    prims[j] = replace(
                        q, components=sorted(prims[j].components + prims[i].components)
                    )
                    alive.remove(i)
                    self.rejected_.append(
                        {
                            "components": prims[i].components,
                            "reason": "explained by a larger primitive",
                        }
                    )
                    break
        return [prims[i] for i in alive]

    def _cone_problem(self, X: np.ndarray, g: _Group, chosen: _Fit) -> str | None:
        """A reason to reject the group when a cone (a frustum such as a bottle's shoulder)
        explains it clearly better (BIC) than its chosen shape, with a half-angle of at
        least ``reject_cones_deg``."""
        cyl = g.fits.get("cylinder")
        if cyl is None:
            return None
        sub = X[self._subsample(g.index)]
        n = len(sub)
        if n < 20:
            return None
        scale_cone, half_angle = fit_cone(sub, cyl.prim)
        if abs(half_angle) < self.reject_cones_deg:
            return None
        scale = robust_scale(chosen.prim.residuals(sub))
        p = N_PARAMS[chosen.prim.type] + (1 if chosen.prim.thickness else 0)
        bic_own = bic(n, scale, p, self.noise_floor_)
        bic_cone = bic(n, scale_cone, N_PARAMS["cone"], self.noise_floor_)
        if bic_cone < bic_own - 10.0:
            return (
                f"a cone (half-angle {abs(half_angle):.0f} deg) fits better than a "
                f"{chosen.prim.type} ({scale_cone * 1e3:.2f} vs {scale * 1e3:.2f} mm)"
            )
        return None

    def _profile_problem(self, x: np.ndarray, p: Primitive) -> str | None:
        """Why a cylinder's radius does not hold along its axis (None when it does)."""
        if p.type != "cylinder" or self.max_radius_change is None:
            return None
        radii, se, offsets, se_off = cylinder_profile(x, p, with_errors=True)
        ok = np.isfinite(radii)
        if ok.sum() < 3:
            return None
        # a slice disagrees when its circle is off (radius, or centre from the axis) by more
        # than the relative tolerance and by more than three of its own standard errors
        # (a short arc's circle is loose)
        tol = self.max_radius_change * p.radius
        off = np.abs(radii[ok] - p.radius)
        bad_r = (off > tol) & (off > 3.0 * se[ok])
        bad_c = (offsets[ok] > tol) & (offsets[ok] > 3.0 * se_off[ok])
        # or the slice radii span more than 3.5 tolerances, beyond three standard errors
        # of the two ends (the Clorox bottle's curled base slice spans 0.15-0.21 of its
        # radius at 6-9 mm voxels, the jug 0.66-0.70)
        lo, hi = int(np.nanargmin(radii)), int(np.nanargmax(radii))
        span = radii[hi] - radii[lo]
        wide = span > 3.5 * tol and span > 3.0 * np.hypot(se[lo], se[hi])
        if bad_r.sum() * 2 > ok.sum() or wide:
            return (
                f"cylinder radius not constant along its axis: slice radii "
                f"{np.round(radii * 1e3, 1).tolist()} mm against {p.radius * 1e3:.1f} mm"
            )
        if bad_c.sum() * 2 > ok.sum():
            return (
                f"cylinder axis not straight: slice centres "
                f"{np.round(offsets * 1e3, 1).tolist()} mm off the axis (r {p.radius * 1e3:.1f} mm)"
            )
        return None

    def _at_most(self, index: np.ndarray) -> np.ndarray:
        """``index``, or a seeded sorted subset of ``max_points`` of it."""
        if self.max_points is None or len(index) <= self.max_points:
            return index
        return np.sort(self._rng.choice(index, self.max_points, replace=False))

    def _final_problem(
        self, x: np.ndarray, p: Primitive, larger: list[Primitive], thr: float
    ) -> str | None:
        """Why a refined primitive on its final points ``x`` is no primitive (None if it is)."""
        return self._profile_problem(x, p) or self._junction_problem(x, p, larger, thr)

    def _grow(
        self,
        X: np.ndarray,
        free: np.ndarray,
        p: Primitive,
        idx: np.ndarray,
        larger: list[Primitive],
        thr: float,
    ) -> tuple[Primitive, np.ndarray] | None:
        """A sphere or cylinder refitted over the unexplained points near it, if that is better.

        A cylinder seeded on one arc of a wall fits that arc alone with a biased radius and
        a tilted axis, and the point threshold keeps the other arc out (the PCL mug with 7
        mm voxels: r 42.3 mm on 292 points; with K0 30: r 42.3 mm, 1.7 deg). Two plain
        refits over the free points (``free``: unexplained or its own) within three point
        thresholds, then a robust one within one, reach the whole wall (r 38.6 mm, 366
        points). The grown primitive replaces ``p`` only when it has more points, fits
        them at the noise level and at most 0.9 times the robust scale that ``p`` has on
        them (on the mug 0.62-0.77; where ``p`` was right already, 1.09-1.39: the Clorox
        bottle, whose curled base a grown fit would follow, stays r 62.7 mm), and when it
        passes the final checks again: growing never makes a primitive of what was none.
        """
        if p.type not in ("sphere", "cylinder") or not self.grow or not len(idx):
            return None
        q, near = p, idx
        try:
            # the trial refits on a seeded subset (as the plain rounds of step 5); the one
            # kept is refitted on every point
            for band, loss in ((3.0, None), (3.0, None), (1.0, self.loss)):
                d = np.abs(_extended(q, 3.0 * thr).residuals(X))
                near = np.flatnonzero(free & (d <= band * thr))
                near = near[_trim_extent(X[near], q, thr)]
                if len(near) < len(idx):
                    return None
                q = _refit(X[self._at_most(near)], q, loss)
            near = np.flatnonzero(free & (np.abs(_extended(q, 3.0 * thr).residuals(X)) <= thr))
            near = near[_trim_extent(X[near], q, thr)]
            sub = self._at_most(near)
            scale = robust_scale(q.residuals(X[sub]))
            if (
                len(near) <= len(idx)
                or scale > self.tol * self.noise_
                or scale > 0.9 * robust_scale(p.residuals(X[sub]))
            ):
                return None
            if len(sub) < len(near):
                q = _refit(X[near], q, self.loss)
        except InputError:
            return None
        q = replace(_axis_segment(q, X[near]), components=p.components)
        if self._final_problem(X[near], q, larger, thr):
            return None
        self.grown_.append(
            {
                "components": p.components,
                "n_points": [len(idx), len(near)],
                "radius_mm": [round(p.radius * 1e3, 2), round(q.radius * 1e3, 2)],
            }
        )
        return q, near

    def _junction_problem(
        self, x: np.ndarray, p: Primitive, larger: list[Primitive], thr: float
    ) -> str | None:
        """Why a sphere or cylinder is where larger primitives meet (None when it is not).

        More than ``max_on_larger`` of its points within ``thr`` of the larger primitives'
        surfaces: a box's rounded edge that a wide cylinder fits at the noise level, and
        that then takes the ring where its surface cuts a face (``caixa.ply`` with K0 30:
        63 % of a 118 mm cylinder's points; the real cylinders of the three scans 0-2 %).
        """
        if p.type == "plane" or self.max_on_larger is None or not larger:
            return None
        dist = np.min(np.column_stack([np.abs(q.residuals(x)) for q in larger]), axis=1)
        share = float(np.mean(dist <= thr))
        if share > self.max_on_larger:
            return (
                f"{p.type} lies where larger primitives meet: {share:.0%} of its points "
                f"within {thr * 1e3:.1f} mm of their surfaces"
            )
        return None

    def _coverage_problem(self, x: np.ndarray, p: Primitive) -> str | None:
        if p.type == "sphere" and self.min_sphere_coverage > 0:
            cov = sphere_coverage(x, p)
            if cov < self.min_sphere_coverage:
                return f"sphere coverage {cov:.2f} < {self.min_sphere_coverage}"
        if p.type == "cylinder" and self.min_cylinder_coverage > 0:
            cov = cylinder_coverage(x, p)
            if cov < self.min_cylinder_coverage:
                return f"cylinder coverage {cov:.2f} < {self.min_cylinder_coverage}"
        return None

    def _adjacency(self, X: np.ndarray, labels: np.ndarray, inlier: np.ndarray) -> set:
        idx = np.flatnonzero(inlier)
        if len(idx) < 2:
            return set()
        k = min(self.n_neighbors + 1, len(idx))
        _, nn = cKDTree(X[idx]).query(X[idx], k=k)
        la = np.repeat(labels[idx], k - 1)
        lb = labels[idx][nn[:, 1:].ravel()]
        cross = la != lb
        pairs = np.stack([np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross])], 1)
        if not len(pairs):
            return set()
        uniq, counts = np.unique(pairs, axis=0, return_counts=True)
        return {
            (int(a), int(b)) for (a, b), c in zip(uniq, counts, strict=True) if c >= self.min_shared
        }

    def _evaluate(
        self,
        X: np.ndarray,
        ga: _Group,
        gb: _Group,
        tau: float,
        shapes: tuple[str, ...] | None = None,
    ):
        """Best acceptable shape (of ``shapes``, default all) for the union of two groups,
        or None."""
        index = np.r_[ga.index, gb.index]
        if len(index) < 6:
            return None
        fits = self._fit(
            X, index, self._axis_hints(ga, gb), shapes=shapes, gate=4.0 * tau, lazy=True
        )
        ok = {}
        na = len(ga.index)
        for shape, f in fits.items():
            r_u = f.prim.residuals(X[index])
            scale_u = robust_scale(r_u)
            if scale_u > tau or robust_scale(r_u[:na]) > tau or robust_scale(r_u[na:]) > tau:
                continue
            ok[shape] = (scale_u, f)
        if not ok:
            return None
        shape = min(ok, key=lambda s: ok[s][1].bic)
        return ok[shape][0], shape, fits

    @staticmethod
    def _assign(
        X: np.ndarray, inlier: np.ndarray, prims: list[Primitive], thr: float
    ) -> np.ndarray:
        """Nearest primitive of each inlier point within ``thr``.

        Distances are to the bounded surfaces, extended (:func:`_extended`) so that a
        primitive can grow along its surface; :func:`_trim_extent` then cuts off what is
        not contiguous.
        """
        # the extended surface contains the primitive's own (an open tube made longer), so
        # its distance is never larger: one residual per primitive is enough
        dist = np.column_stack([np.abs(_extended(p, 3.0 * thr).residuals(X)) for p in prims])
        out = np.argmin(dist, axis=1)
        ok = inlier & (dist[np.arange(len(X)), out] <= thr)
        return np.where(ok, out, -1).astype(np.int64)


def _alike(a: Primitive, b: Primitive, radius_ratio: float = 0.15, max_deg: float = 10.0):
    """Radii within ``radius_ratio`` of the larger and, for cylinders, axes within
    ``max_deg``: two arcs that may be one surface (arcs of radius 40 and 20 mm opposite
    each other are also fitted by one 30 mm circle; they must not be joined)."""
    if abs(a.radius - b.radius) > radius_ratio * max(a.radius, b.radius):
        return False
    if a.type == "cylinder":
        return float(np.degrees(np.arccos(min(1.0, abs(float(a.axis @ b.axis)))))) <= max_deg
    return True


def _quadric_scale(x: np.ndarray) -> float:
    """Robust scale of the residuals of a quadratic height field ``w = q(u, v)`` in the
    points' PCA frame: a cheap, shape-agnostic noise estimate for a smooth surface patch
    (written by hand: a 6-parameter linear least-squares problem)."""
    y = x - x.mean(axis=0)
    _, _, vt = np.linalg.svd(y, full_matrices=False)
    u, v, w = (y @ vt.T).T
    a = np.column_stack([u * u, u * v, v * v, u, v, np.ones_like(u)])
    sol, *_ = np.linalg.lstsq(a, w, rcond=None)
    return robust_scale(w - a @ sol)


def _transfer_scale(X: np.ndarray, ga: _Group, gb: _Group, n_max: int = 150) -> float:
    """How well one part's models explain the *other* part: the smallest robust scale of
    one group's points under any model fitted to the other group."""
    best = np.inf
    for src, dst in ((ga, gb), (gb, ga)):
        idx = dst.index if len(dst.index) <= n_max else dst.index[:: len(dst.index) // n_max + 1]
        for f in src.fits.values():
            best = min(best, robust_scale(f.prim.residuals(X[idx])))
    return best


def _one_way_scale(X: np.ndarray, src: _Group, dst: _Group, n_max: int = 150) -> float:
    """Smallest robust scale of ``dst``'s points under ``src``'s models."""
    idx = dst.index if len(dst.index) <= n_max else dst.index[:: len(dst.index) // n_max + 1]
    return min((robust_scale(f.prim.residuals(X[idx])) for f in src.fits.values()), default=np.inf)


def _largest_run(t: np.ndarray, max_gap: float) -> np.ndarray:
    """Mask of the values in the largest run of sorted ``t`` with gaps <= ``max_gap``."""
    order = np.argsort(t)
    ts = t[order]
    breaks = np.flatnonzero(np.diff(ts) > max_gap)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks + 1, len(ts)]
    k = int(np.argmax(ends - starts))
    mask = np.zeros(len(t), dtype=bool)
    mask[order[starts[k] : ends[k]]] = True
    return mask


def _extended(p: Primitive, min_margin: float, fraction: float = 0.5) -> Primitive:
    """The primitive grown at each end: a cylinder by ``fraction`` of its height plus
    ``min_margin`` (a neck found on its upper part grows down to the shoulder). Planes
    and spheres stay as they are (a board's edge is where its trace stops: a lift-off
    just beyond it must not widen the board, nor tilt its minimum-area rectangle)."""
    if p.type == "cylinder" and p.height is not None:
        return replace(p, height=p.height * (1 + 2 * fraction) + 2 * min_margin)
    return p


def _trim_extent(x: np.ndarray, p: Primitive, thr: float, gap_factor: float = 20.0) -> np.ndarray:
    """Mask of points in the main run of a cylinder's axial / a plane's in-plane positions.

    A gap larger than ``max(gap_factor * median gap, 3 * thr)`` ends the run: stray points
    (an approach path crossing the surface's extension) are cut off.
    """
    if len(x) < 3 or p.type == "sphere":
        return np.ones(len(x), dtype=bool)
    y = x - p.center
    coords = [y @ p.axis] if p.type == "cylinder" else [y @ p.frame[:, 0], y @ p.frame[:, 1]]
    keep = np.ones(len(x), dtype=bool)
    for t in coords:
        gaps = np.diff(np.sort(t[keep]))
        max_gap = max(gap_factor * float(np.median(gaps)) if len(gaps) else 0.0, 3.0 * thr)
        sub = _largest_run(t[keep], max_gap)
        idx = np.flatnonzero(keep)
        keep[idx[~sub]] = False
    return keep


def sphere_coverage(
    points: np.typing.ArrayLike, sphere: Primitive, n_z: int = 6, n_phi: int = 12
) -> float:
    """Fraction of a sphere's surface reached by the points.

    The directions from the centre are binned into ``n_z * n_phi`` equal-area cells
    (uniform in ``cos(polar angle)`` and in azimuth); the fraction of occupied cells.
    """
    y = np.asarray(points, dtype=np.float64) - sphere.center
    norm = np.linalg.norm(y, axis=1)
    y = y[norm > 0] / norm[norm > 0, None]
    if not len(y):
        return 0.0
    iz = np.minimum(((y[:, 2] + 1.0) / 2.0 * n_z).astype(int), n_z - 1)
    ip = np.minimum(
        ((np.arctan2(y[:, 1], y[:, 0]) + np.pi) / (2 * np.pi) * n_phi).astype(int), n_phi - 1
    )
    return len(np.unique(iz * n_phi + ip)) / (n_z * n_phi)


def cylinder_coverage(
    points: np.typing.ArrayLike, cylinder: Primitive, n_sectors: int = 36
) -> float:
    """Fraction of the turn around a cylinder's axis reached by the points (``n_sectors``)."""
    y = np.asarray(points, dtype=np.float64) - cylinder.center
    u, v = y @ cylinder.frame[:, 0], y @ cylinder.frame[:, 1]
    sector = np.minimum(
        ((np.arctan2(v, u) + np.pi) / (2 * np.pi) * n_sectors).astype(int), n_sectors - 1
    )
    return len(np.unique(sector)) / n_sectors


def cylinder_profile(
    points: np.typing.ArrayLike,
    cylinder: Primitive,
    n_slices: int = 5,
    min_slice: int = 8,
    with_errors: bool = False,
):
    """Radius of each of ``n_slices`` slices of equal count along a cylinder's axis.

    Each slice's points, projected on the plane normal to the axis, get a circle of their
    own (algebraic least squares, Kasa's fit: centre and radius free; a few lines of
    numpy, no library fits a 2-D circle this way). On a cylinder every slice has the
    cylinder's radius; on a jug, a bottle's shoulder or a handle it changes along the
    axis. NaN for a slice of fewer than ``min_slice`` points. With ``with_errors``: the
    radii, their standard errors (from the linear fit's covariance, to first order), the
    distance of each slice's centre from the axis (a bent tube, such as a mug's handle,
    has round slices whose centres leave a straight axis) and its standard error.
    """
    y = np.asarray(points, dtype=np.float64) - cylinder.center
    t = y @ cylinder.axis
    u, v = y @ cylinder.frame[:, 0], y @ cylinder.frame[:, 1]
    order = np.argsort(t, kind="stable")
    radii, errors = np.full(n_slices, np.nan), np.full(n_slices, np.nan)
    offsets, offset_errors = np.full(n_slices, np.nan), np.full(n_slices, np.nan)
    for k, part in enumerate(np.array_split(order, n_slices)):
        if len(part) < min_slice:
            continue
        a = np.c_[2 * u[part], 2 * v[part], np.ones(len(part))]
        b = u[part] ** 2 + v[part] ** 2
        (cu, cv, c0), *_ = np.linalg.lstsq(a, b, rcond=None)
        r = np.sqrt(max(c0 + cu * cu + cv * cv, 0.0))
        radii[k], offsets[k] = r, np.hypot(cu, cv)
        if with_errors and r > 0:
            res = b - a @ np.array([cu, cv, c0])
            cov = np.linalg.pinv(a.T @ a) * (res @ res) / max(len(part) - 3, 1)
            g = np.array([cu, cv, 0.5]) / r  # gradient of sqrt(c0 + cu^2 + cv^2)
            errors[k] = float(np.sqrt(max(g @ cov @ g, 0.0)))
            # the offset's error along its own direction (any direction when it is 0)
            d = np.array([cu, cv]) / offsets[k] if offsets[k] > 0 else np.array([1.0, 0.0])
            offset_errors[k] = float(np.sqrt(max(d @ cov[:2, :2] @ d, 0.0)))
    if with_errors:
        return radii, errors, offsets, offset_errors
    return radii


def _axis_segment(p: Primitive, x: np.ndarray) -> Primitive:
    """A cylinder's axis segment from its final points ``x``: height = their extent along
    the axis, centre = its midpoint (DESIGN.md), as ``fit_cylinder`` sets it for the points
    it fitted; other shapes as they are."""
    if p.type != "cylinder" or not len(x):
        return p
    t = (x - p.center) @ p.axis
    tmin, tmax = float(t.min()), float(t.max())
    return replace(p, center=p.center + p.axis * 0.5 * (tmin + tmax), height=tmax - tmin)


def _refit(points: np.ndarray, p: Primitive, loss: str | None) -> Primitive:
    """Geometric least-squares refit of ``p`` on its own points (same shape), started from
    ``p``: with the robust ``loss`` through scipy, or (``loss=None``) plain and fast."""
    kw = {"loss": loss} if loss is not None else {"solver": "fast"}
    if p.type == "sphere":
        return fit_sphere(points, center0=p.center, radius0=p.radius, **kw)
    if p.type == "cylinder":  # started from its axis; a coarse search as a safety net
        return fit_cylinder(points, axis0=p.axis, n_starts=1, n_directions=12, **kw)
    return fit_plane(points, two_sided=bool(p.thickness), **kw)
