"""Random synthetic noisy shapes, and the paper's training and evaluation of the shape
classifier on them (:func:`train_classifier`, :func:`evaluate_classifier`).

The classifier (:class:`~pointshape.primitives.classifier.ShapeClassifier`) only learns from
data it is given; this module draws the data and calls it.

The paper (IV-A) learns its histograms from "20.000 synthetic shapes representing sphere,
cylinder and plane, all with Gaussian noise" and scores on "3000 trials (i.e., 1000 randomly
for each shape)", without saying how the shapes were drawn. This module fixes one protocol,
:data:`PAPER_PROTOCOL`, and documents it (see ``docs/classifier.md``):

- classes in turn: shape ``i`` is ``SHAPE_CLASSES[i % 3]`` (so 3,000 trials are exactly 1,000
  per class);
- whole shapes, points sampled uniformly on the surface: the sphere's whole surface, the
  cylinder's lateral surface (no caps; a grasp trace of a bottle has none, and the ideal
  covariance diag(r^2/2, r^2/2, h^2/12) of the paper's matching is that of the lateral
  surface), a filled rectangle for the plane;
- size: sphere and cylinder radius, and the rectangle's long side, log-uniform in
  [2 cm, 50 cm] (the features are scale-invariant, so this only checks that);
- aspect: cylinder ``h / (2 r)`` log-uniform in [0.1, 5] (from a flat ring to a long tube;
  ``h / (2 r)`` = 1.22 has the covariance of a sphere), rectangle ``b / a`` uniform in
  [0.2, 1];
- orientation uniformly random (a uniform random rotation), centre uniform in a 1 m cube;
- point count uniform in [100, 1000];
- isotropic Gaussian noise with standard deviation ``f * rms`` where ``rms`` is the RMS
  distance of the noise-free surface to its centroid (``r`` for a sphere,
  ``sqrt(r^2 + h^2 / 12)`` for a cylinder, ``sqrt((a^2 + b^2) / 12)`` for a rectangle) and
  ``f`` uniform in [1 %, 5 %]. This is what "the paper's noise" means here.

Shapes are drawn, vectorised, in blocks of 500 from ``np.random.default_rng([seed, block])``:
a set is deterministic for a seed, shape ``i`` does not depend on the length of the set, and
sets with different seeds share no shape.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

from pointshape.errors import InputError
from pointshape.primitives.classifier import DEFAULT_FEATURES, ShapeClassifier
from pointshape.primitives.features import (
    SHAPE_CLASSES,
    FeatureKind,
    check_kind,
    segment_features,
)

__all__ = [
    "BLOCK_SIZE",
    "CYLINDER_BUCKETS",
    "PLANE_BUCKETS",
    "SPHERE_BUCKETS",
    "PAPER_PROTOCOL",
    "SHAPE_CLASSES",
    "RandomShapes",
    "ShapeBatch",
    "ShapeProtocol",
    "SyntheticShape",
    "evaluate_classifier",
    "random_batch",
    "random_shape",
    "rms_radius",
    "sample_cylinder",
    "sample_rectangle",
    "sample_sphere",
    "synthetic_features",
    "train_classifier",
    "training_protocol",
]


def _check_range(name: str, lo: float, hi: float, minimum: float = 0.0) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi) and minimum <= lo <= hi):
        raise InputError(f"protocol {name}: expected {minimum} <= low <= high, got ({lo}, {hi})")


@dataclass(frozen=True)
class ShapeProtocol:
    """How random training / evaluation shapes are drawn (all ranges are inclusive).

    Parameters
    ----------
    size : (float, float)
        Sphere / cylinder radius and rectangle long side, metres, log-uniform.
    cylinder_aspect : (float, float)
        Cylinder ``height / (2 radius)``, log-uniform.
    plane_aspect : (float, float)
        Rectangle ``short side / long side``, uniform, within (0, 1].
    n_points : (int, int)
        Points per shape, uniform integers.
    noise : (float, float)
        Noise standard deviation as a fraction of the shape's RMS radius, uniform.
    """

    size: tuple[float, float] = (0.02, 0.5)
    cylinder_aspect: tuple[float, float] = (0.1, 10.0)
    plane_aspect: tuple[float, float] = (0.2, 1.0)
    n_points: tuple[int, int] = (100, 1000)
    noise: tuple[float, float] = (0.01, 0.05)

    def __post_init__(self) -> None:
        _check_range("size", *self.size, minimum=1e-9)
        _check_range("cylinder_aspect", *self.cylinder_aspect, minimum=1e-6)
        _check_range("plane_aspect", *self.plane_aspect, minimum=1e-6)
        if self.plane_aspect[1] > 1:
            raise InputError(
                f"protocol plane_aspect: expected values <= 1, got {self.plane_aspect}"
            )
        _check_range("n_points", *self.n_points, minimum=3)
        _check_range("noise", *self.noise)

    def to_dict(self) -> dict[str, list[float]]:
        """The protocol as plain lists (for JSON and ``.npz`` metadata)."""
        return {k: list(getattr(self, k)) for k in self.__dataclass_fields__}


#: The default protocol (see the module docstring).
PAPER_PROTOCOL = ShapeProtocol()


@dataclass(frozen=True)
class SyntheticShape:
    """One random shape.

    Attributes
    ----------
    points : ndarray, shape (n_points, 3)
        Noisy surface samples, metres.
    label : int
        Index into :data:`SHAPE_CLASSES`.
    kind : str
        ``SHAPE_CLASSES[label]``.
    aspect : float
        Cylinder ``h / (2 r)``, rectangle ``b / a``, 1 for a sphere.
    size : float
        Radius (sphere, cylinder) or long side (rectangle), metres.
    noise_std : float
        Standard deviation of the added noise, metres.
    rotation : ndarray, shape (3, 3)
        Shape frame to world (the cylinder axis and plane normal are the shape's z).
    center : ndarray, shape (3,)
    """

    points: np.ndarray
    label: int
    kind: str
    aspect: float
    size: float
    noise_std: float
    rotation: np.ndarray = field(repr=False)
    center: np.ndarray = field(repr=False)


def _surface(label: int, u: np.ndarray, size: np.ndarray, aspect: np.ndarray) -> np.ndarray:
    """Map uniform samples u in [0, 1)^2 to uniform samples on one class's noise-free surface.

    The sphere by Archimedes' theorem (z uniform in [-r, r], azimuth uniform), the cylinder's
    lateral surface (z uniform in [-h/2, h/2], azimuth uniform), the rectangle (x, y
    uniform). Shape frame: cylinder axis and plane normal along z.

    Parameters
    ----------
    label : int
        0 sphere, 1 cylinder, 2 rectangle.
    u : ndarray, shape (n_points, 2)
    size, aspect : float or ndarray, shape (n_points,)
        Radius (sphere, cylinder) or long side ``a``; ``h / (2 r)`` or ``b / a``.

    Returns
    -------
    points : ndarray, shape (n_points, 3)
    """
    out = np.empty((u.shape[0], 3))
    if label == 2:
        out[:, 0] = size * (u[:, 0] - 0.5)
        out[:, 1] = aspect * size * (u[:, 1] - 0.5)
        out[:, 2] = 0.0
        return out
    phi = 2.0 * np.pi * u[:, 1]
    t = 2.0 * u[:, 0] - 1.0
    if label == 0:
        rho = size * np.sqrt(np.clip(1.0 - t * t, 0.0, None))
        out[:, 2] = size * t
    else:
        rho = size
        out[:, 2] = size * aspect * t
    out[:, 0] = rho * np.cos(phi)
    out[:, 1] = rho * np.sin(phi)
    return out


def sample_sphere(n_points: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform samples on a whole sphere centred at the origin, shape (n_points, 3)."""
    return _surface(0, rng.random((n_points, 2)), radius, 1.0)


def sample_cylinder(
    n_points: int, radius: float, height: float, rng: np.random.Generator
) -> np.ndarray:
    """Uniform samples on the lateral surface of a cylinder with axis z, centred at the origin."""
    return _surface(1, rng.random((n_points, 2)), radius, height / (2.0 * radius))


def sample_rectangle(n_points: int, a: float, b: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform samples on an a x b rectangle in the xy plane, centred at the origin."""
    return _surface(2, rng.random((n_points, 2)), a, b / a)


def rms_radius(label, size, aspect):
    """RMS distance of the noise-free surface to its centroid (the noise scale).

    ``r`` for a sphere, ``sqrt(r^2 + h^2 / 12)`` for a cylinder, ``sqrt((a^2 + b^2) / 12)`` for
    a rectangle (``size`` = r or a, ``aspect`` = h / (2 r) or b / a).
    """
    label = np.asarray(label)
    size, aspect = np.asarray(size, dtype=float), np.asarray(aspect, dtype=float)
    return np.where(
        label == 0,
        size,
        np.where(
            label == 1,
            size * np.sqrt(1.0 + aspect**2 / 3.0),
            size * np.sqrt((1.0 + aspect**2) / 12.0),
        ),
    )


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


@dataclass(frozen=True)
class ShapeBatch:
    """A batch of random shapes, their points in one flat array (what training consumes).

    The points are stored class by class (all spheres, then cylinders, then planes) in the
    shapes' own frames (centred, cylinder axis / plane normal along z), noise included: the
    features are invariant to rotation and translation and the noise is isotropic, so
    training computes them there and saves the rigid motion; :meth:`shape` applies it.

    Attributes
    ----------
    local_points : ndarray, shape (total_points, 3)
        Segment ``s`` (``counts[order[s]]`` rows, consecutive) belongs to shape ``order[s]``.
    order : ndarray of int, shape (batch,)
        Shape index of each segment.
    starts : ndarray of int, shape (batch,)
        First row of each shape's points in ``local_points`` (indexed by shape).
    counts : ndarray of int, shape (batch,)
    labels : ndarray of int, shape (batch,)
    aspect, size, noise_std : ndarray, shape (batch,)
    rotation : ndarray, shape (batch, 3, 3)
        Shape frame to world.
    center : ndarray, shape (batch, 3)
    """

    local_points: np.ndarray
    order: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    labels: np.ndarray
    aspect: np.ndarray
    size: np.ndarray
    noise_std: np.ndarray
    rotation: np.ndarray
    center: np.ndarray

    def __len__(self) -> int:
        return int(self.counts.shape[0])

    def world_points(self, j: int) -> np.ndarray:
        """Points of shape ``j`` in the world frame, shape (counts[j], 3)."""
        local = self.local_points[self.starts[j] : self.starts[j] + self.counts[j]]
        return local @ self.rotation[j].T + self.center[j]

    def shape(self, j: int) -> SyntheticShape:
        """Shape ``j`` of the batch, in the world frame."""
        lab = int(self.labels[j])
        return SyntheticShape(
            self.world_points(j),
            lab,
            SHAPE_CLASSES[lab],
            float(self.aspect[j]),
            float(self.size[j]),
            float(self.noise_std[j]),
            self.rotation[j].copy(),
            self.center[j].copy(),
        )

    def take(self, stop: int) -> ShapeBatch:
        """The first ``stop`` shapes (same points; the rest dropped)."""
        if stop >= len(self):
            return self
        keep_seg = self.order < stop
        rows = np.repeat(keep_seg, self.counts[self.order])
        order = self.order[keep_seg]
        seg_counts = self.counts[order]
        starts = np.empty(stop, dtype=np.int64)
        starts[order] = np.concatenate([[0], np.cumsum(seg_counts)[:-1]])
        return ShapeBatch(
            self.local_points[rows],
            order,
            starts,
            self.counts[:stop],
            self.labels[:stop],
            self.aspect[:stop],
            self.size[:stop],
            self.noise_std[:stop],
            self.rotation[:stop],
            self.center[:stop],
        )

    def segment_counts(self) -> np.ndarray:
        """Point counts in storage order (``counts[order]``), for segment-wise features."""
        return self.counts[self.order]


def random_batch(
    labels: np.typing.ArrayLike, rng: np.random.Generator, protocol: ShapeProtocol = PAPER_PROTOCOL
) -> ShapeBatch:
    """Draw one random noisy shape per entry of ``labels``, vectorised.

    Parameters
    ----------
    labels : array-like of int, shape (batch,)
        Indices into :data:`SHAPE_CLASSES`.
    rng : numpy.random.Generator
    protocol : ShapeProtocol

    Returns
    -------
    ShapeBatch
    """
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.size == 0 or not np.isin(labels, (0, 1, 2)).all():
        raise InputError(
            f"labels must be a non-empty 1-D array of 0, 1, 2 ({', '.join(SHAPE_CLASSES)})"
        )
    p, b = protocol, labels.shape[0]
    counts = rng.integers(p.n_points[0], p.n_points[1] + 1, b)
    size = _log_uniform(rng, *p.size, b)
    cyl_aspect = _log_uniform(rng, *p.cylinder_aspect, b)
    plane_aspect = rng.uniform(*p.plane_aspect, b)
    aspect = np.where(labels == 0, 1.0, np.where(labels == 1, cyl_aspect, plane_aspect))
    noise_std = rng.uniform(*p.noise, b) * rms_radius(labels, size, aspect)
    # Uniform random rotations from normalised 4-D Gaussians (drawn by numpy, so the stream
    # does not depend on how scipy's Rotation.random draws).
    quat = rng.standard_normal((b, 4))
    rotation = Rotation.from_quat(quat / np.linalg.norm(quat, axis=1, keepdims=True)).as_matrix()
    center = rng.uniform(-0.5, 0.5, (b, 3))
    order = np.argsort(labels, kind="stable")
    seg_counts = counts[order]
    seg_starts = np.concatenate([[0], np.cumsum(seg_counts)[:-1]])
    starts = np.empty(b, dtype=np.int64)
    starts[order] = seg_starts
    total = int(seg_counts.sum())
    u = rng.random((total, 2))
    local = rng.standard_normal((total, 3))
    local *= np.repeat(noise_std[order], seg_counts)[:, None]
    seg_label = labels[order]
    for lab in (0, 1, 2):
        segs = np.flatnonzero(seg_label == lab)
        if segs.size == 0:
            continue
        lo = seg_starts[segs[0]]
        hi = seg_starts[segs[-1]] + seg_counts[segs[-1]]
        rows = slice(lo, hi)
        idx = order[segs]
        local[rows] += _surface(
            lab, u[rows], np.repeat(size[idx], counts[idx]), np.repeat(aspect[idx], counts[idx])
        )
    return ShapeBatch(
        local, order, starts, counts, labels.copy(), aspect, size, noise_std, rotation, center
    )


def random_shape(
    label: int, rng: np.random.Generator, protocol: ShapeProtocol = PAPER_PROTOCOL
) -> SyntheticShape:
    """Draw one random noisy shape of class ``SHAPE_CLASSES[label]`` (see the module docstring)."""
    if isinstance(label, bool) or label not in (0, 1, 2):
        raise InputError(f"label must be 0, 1 or 2 ({', '.join(SHAPE_CLASSES)}), got {label!r}")
    return random_batch(np.array([label]), rng, protocol).shape(0)


#: Shapes drawn from one generator. Fixed: changing it changes every random set.
BLOCK_SIZE = 500


class RandomShapes(Sequence):
    """A lazy, deterministic sequence of random shapes (classes in turn).

    Shapes are drawn in blocks of :data:`BLOCK_SIZE`; block ``k`` (shapes ``500 k`` to
    ``500 k + 499``) comes from ``np.random.default_rng([random_state, k])``, so shape ``i``
    does not depend on ``n_shapes``, and sets with different seeds share no shape.

    Parameters
    ----------
    n_shapes : int
        Length of the sequence.
    protocol : ShapeProtocol
        How shapes are drawn; :data:`PAPER_PROTOCOL` by default.
    random_state : int
        Seed.

    Attributes
    ----------
    labels : ndarray of int, shape (n_shapes,)
        ``i % 3``: index into :data:`SHAPE_CLASSES`.

    Examples
    --------
    >>> from pointshape.sim.training import RandomShapes
    >>> shapes = RandomShapes(3000, random_state=1)
    >>> s = shapes[1]
    >>> s.kind, s.points.shape[1]
    ('cylinder', 3)
    """

    def __init__(
        self, n_shapes: int, *, protocol: ShapeProtocol = PAPER_PROTOCOL, random_state: int = 0
    ) -> None:
        if isinstance(n_shapes, bool) or not isinstance(n_shapes, int | np.integer) or n_shapes < 1:
            raise InputError(f"n_shapes must be a positive integer, got {n_shapes!r}")
        if (
            isinstance(random_state, bool)
            or not isinstance(random_state, int | np.integer)
            or random_state < 0
        ):
            raise InputError(f"random_state must be a non-negative integer, got {random_state!r}")
        if not isinstance(protocol, ShapeProtocol):
            raise InputError(f"protocol must be a ShapeProtocol, got {type(protocol).__name__}")
        self.n_shapes = int(n_shapes)
        self.protocol = protocol
        self.random_state = int(random_state)
        self.labels = np.arange(self.n_shapes) % len(SHAPE_CLASSES)
        self._cache: tuple[int, ShapeBatch] | None = None

    def __len__(self) -> int:
        return self.n_shapes

    def block(self, k: int) -> ShapeBatch:
        """Block ``k`` of the sequence (the last one may be shorter)."""
        n_blocks = -(-self.n_shapes // BLOCK_SIZE)
        if not 0 <= k < n_blocks:
            raise IndexError(f"block {k} out of range for {n_blocks} blocks")
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        rng = np.random.default_rng([self.random_state, k])
        labels = np.arange(k * BLOCK_SIZE, (k + 1) * BLOCK_SIZE) % len(SHAPE_CLASSES)
        batch = random_batch(labels, rng, self.protocol)
        batch = batch.take(min(BLOCK_SIZE, self.n_shapes - k * BLOCK_SIZE))
        self._cache = (k, batch)
        return batch

    def blocks(self) -> Iterator[ShapeBatch]:
        """Every block in turn (a generator: one block in memory at a time)."""
        for k in range(-(-self.n_shapes // BLOCK_SIZE)):
            yield self.block(k)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self.n_shapes))]
        i = int(i)
        if i < 0:
            i += self.n_shapes
        if not 0 <= i < self.n_shapes:
            raise IndexError(f"shape index {i} out of range for {self.n_shapes} shapes")
        return self.block(i // BLOCK_SIZE).shape(i % BLOCK_SIZE)

    def __iter__(self) -> Iterator[SyntheticShape]:
        for batch in self.blocks():
            for j in range(len(batch)):
                yield batch.shape(j)

    def clouds(self) -> Iterator[np.ndarray]:
        """The points of each shape in turn."""
        for s in self:
            yield s.points

    def with_protocol(self, **changes) -> RandomShapes:
        """The same sequence under a protocol with some fields changed."""
        return RandomShapes(
            self.n_shapes,
            protocol=replace(self.protocol, **changes),
            random_state=self.random_state,
        )


def _as_protocol(protocol) -> ShapeProtocol:
    """``protocol`` (a ShapeProtocol, its ``to_dict()``, or None for the paper's) as a
    :class:`ShapeProtocol`."""
    if protocol is None or (isinstance(protocol, dict) and not protocol):
        return PAPER_PROTOCOL
    if isinstance(protocol, dict):
        try:
            return ShapeProtocol(**{k: tuple(v) for k, v in protocol.items()})
        except TypeError as exc:
            raise InputError(f"protocol: {exc}") from None
    if not isinstance(protocol, ShapeProtocol):
        raise InputError(
            f"protocol must be a ShapeProtocol or a dict, got {type(protocol).__name__}"
        )
    return protocol


def training_protocol(clf: ShapeClassifier) -> ShapeProtocol:
    """The protocol a classifier's training shapes were drawn with (the paper's if it
    records none)."""
    return _as_protocol(clf.protocol)


def train_classifier(
    features: FeatureKind = DEFAULT_FEATURES,
    *,
    n_shapes: int = 20000,
    protocol: ShapeProtocol | dict | None = None,
    random_state: int = 0,
    **params,
) -> ShapeClassifier:
    """The paper's training (IV-A): a :class:`ShapeClassifier` fitted on ``n_shapes`` random
    synthetic noisy shapes drawn with ``protocol`` (:data:`PAPER_PROTOCOL` by default).

    Parameters
    ----------
    features : {"paper", "extended"}
    n_shapes : int
        Random training shapes (the paper: 20,000), classes in turn.
    protocol : ShapeProtocol or dict, optional
    random_state : int
        Seed of the training shapes (recorded with the model).
    **params
        Other :class:`ShapeClassifier` parameters (``bins``, ``bin_spacing``, ``smoothing``,
        ``alpha``).

    Returns
    -------
    ShapeClassifier
        Fitted; its ``protocol``, ``n_shapes`` and ``random_state`` record the training set.
    """
    clf = ShapeClassifier(
        features, n_shapes=n_shapes, protocol=protocol, random_state=random_state, **params
    )
    clf._check_params()
    proto = _as_protocol(protocol)
    clf.protocol = proto.to_dict()
    shapes = RandomShapes(n_shapes, protocol=proto, random_state=random_state)
    return clf.fit_features(*synthetic_features(shapes, features))


def synthetic_features(
    shapes: RandomShapes, features: FeatureKind = DEFAULT_FEATURES
) -> tuple[np.ndarray, np.ndarray]:
    """Features and labels of a :class:`~pointshape.sim.training.RandomShapes` set, fast.

    Computed block by block in the shapes' own frames (the features are rotation- and
    translation-invariant and the noise isotropic, so this equals
    ``eigen_features(shapes[i].points)`` to rounding).

    Returns
    -------
    X : ndarray, shape (n_shapes, n_features)
    y : ndarray of int, shape (n_shapes,)
    """
    check_kind(features)
    rows = []
    for batch in shapes.blocks():
        f, _ = segment_features(batch.local_points, batch.segment_counts(), features)
        out = np.empty_like(f)
        out[batch.order] = f
        rows.append(out)
    return np.concatenate(rows), shapes.labels.copy()


#: Cylinder ``h / (2 r)`` bucket edges for the per-aspect accuracy of :func:`evaluate_classifier`
#: (1.22 = sqrt(6) / 2 is the cylinder with the covariance of a sphere).
CYLINDER_BUCKETS = (0.0, 0.25, 0.5, 0.8, 1.0, 1.15, 1.3, 1.5, 2.0, 3.0, np.inf)
#: Sphere point-count bucket edges (few points: a noisier covariance).
SPHERE_BUCKETS = (0, 200, 400, 700, 1000, np.inf)
#: Rectangle ``b / a`` bucket edges.
PLANE_BUCKETS = (0.0, 0.4, 0.6, 0.8, 0.9, 1.0)


def _buckets(mask, aspect, truth, pred, edges) -> list[dict]:
    """Accuracy and predictions per aspect range [low, high) (the last range includes high)."""
    rows = []
    last = len(edges) - 2
    for k, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        upper = aspect <= hi if k == last else aspect < hi
        m = mask & (aspect >= lo) & upper
        n = int(m.sum())
        if n == 0:
            continue
        rows.append(
            {
                "low": float(lo),
                "high": None if np.isinf(hi) else float(hi),
                "n": n,
                "accuracy": float((pred[m] == truth[m]).mean()),
                "predicted": {SHAPE_CLASSES[c]: int((pred[m] == c).sum()) for c in range(3)},
            }
        )
    return rows


def evaluate_classifier(
    clf: ShapeClassifier,
    trials: int = 3000,
    *,
    random_state: int = 1,
    protocol: ShapeProtocol | None = None,
) -> dict:
    """Score a classifier on fresh random shapes: the paper's protocol (1000 per class).

    The shapes are rotated and translated (world frame), so the test also checks the
    features' invariance.

    Parameters
    ----------
    clf : ShapeClassifier
        A fitted classifier.
    trials : int
        Random shapes, classes in turn (3000: 1000 per class).
    random_state : int
        Seed of the test shapes; must differ from the training seed.
    protocol : ShapeProtocol, optional
        Defaults to the classifier's training protocol.

    Returns
    -------
    report : dict
        ``accuracy``; ``confusion`` (3 x 3 list, rows = truth, columns = prediction, in
        ``classes`` order); ``per_class`` accuracy; ``cylinder_buckets``, ``plane_buckets``
        and ``sphere_buckets`` (accuracy and predictions per ``h / (2 r)``, ``b / a`` or
        point-count range [low, high)); ``features``,
        ``trials``, ``random_state``, ``train_random_state``, ``protocol``.
    """
    clf._check_fitted()
    if random_state == clf.random_state:
        raise InputError(
            f"evaluation seed {random_state} equals the training seed: choose another one"
        )
    proto = protocol or training_protocol(clf)
    shapes = RandomShapes(trials, protocol=proto, random_state=random_state)
    rows, aspect, counts = [], [], []
    for batch in shapes.blocks():
        world = np.concatenate([batch.world_points(j) for j in range(len(batch))])
        f, _ = segment_features(world, batch.counts, clf.features)
        rows.append(f)
        aspect.append(batch.aspect)
        counts.append(batch.counts)
    X, aspect, truth = np.concatenate(rows), np.concatenate(aspect), shapes.labels
    counts = np.concatenate(counts).astype(float)
    pred = clf.predict_proba_features(X).argmax(axis=1)
    confusion = np.zeros((3, 3), dtype=int)
    np.add.at(confusion, (truth, pred), 1)
    return {
        "features": clf.features,
        "trials": int(trials),
        "accuracy": float((pred == truth).mean()),
        "classes": list(SHAPE_CLASSES),
        "confusion": confusion.tolist(),
        "per_class": {
            SHAPE_CLASSES[c]: float(confusion[c, c] / confusion[c].sum())
            for c in range(3)
            if confusion[c].sum()
        },
        "cylinder_buckets": _buckets(truth == 1, aspect, truth, pred, CYLINDER_BUCKETS),
        "plane_buckets": _buckets(truth == 2, aspect, truth, pred, PLANE_BUCKETS),
        "sphere_buckets": _buckets(truth == 0, counts, truth, pred, SPHERE_BUCKETS),
        "random_state": int(random_state),
        "train_random_state": int(clf.random_state),
        "n_shapes_train": int(clf.n_shapes_),
        "protocol": proto.to_dict(),
    }
