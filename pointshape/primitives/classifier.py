"""Bayes histogram classifier of basic shapes (paper IV-A, eq. 6).

The paper learns one 100 x 100 histogram per class (sphere, cylinder, plane) of two
normalised covariance eigenvalues from 20,000 random synthetic noisy shapes, normalises each
into a likelihood :math:`P(e_{mid}, e_{min} | s)` and classifies by Bayes' rule with uniform
priors:

.. math::

    P(s | e) = \\frac{P(e | s) P(s)}{\\sum_j P(e | s_j) P(s_j)}

:class:`ShapeClassifier` does exactly that, with three documented choices (see
``docs/classifier.md``):

- **Bins uniform in** :math:`\\sqrt{e}` (``bin_spacing="sqrt"``, the default): the edges are
  ``linspace(0, 1, 101) ** 2``. Planes have :math:`e_{min} < 0.005` and flat cylinders a
  little more; linear bins of width 0.01 put both in the same first row.
  ``bin_spacing="linear"`` gives the paper's plain grid.
- **Smoothing**: each class's count histogram is blurred with a Gaussian of ``smoothing``
  bins (1 by default; 0 turns it off; 20,000 shapes leave most of a 100 x 100 grid empty, so
  an unsmoothed histogram is a poor density estimate), then a Dirichlet pseudo-count
  ``alpha`` (1e-3 by default) is added to every bin so that no likelihood is exactly zero:
  :math:`P(b | s) = (n_{b,s} + \\alpha) / (N_s + \\alpha B)`.
- **Extended features** (``features="extended"``): a second 100 x 100 histogram over
  ``(cv_radial, cv_axial)`` (see :mod:`pointshape.primitives.features`), combined with the
  first as a naive-Bayes product :math:`P(e, c | s) = P(e | s) P(c | s)`. A 4-D histogram
  would be empty almost everywhere at 20,000 shapes.

The trained model is a ``.npz`` file (no pickle) holding the histograms, bin edges, feature
kind, training seed, number of shapes and protocol; the shipped ones
(``pointshape/data/shape_classifier_{paper,extended}.npz``) are reproducible from their seed.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pointshape.errors import DataFormatError, InputError
from pointshape.primitives.features import (
    FEATURE_NAMES,
    SHAPE_CLASSES,
    FeatureKind,
    check_kind,
    eigen_features,
)

#: Folder of the shipped models (package data).
DATA_DIR = Path(__file__).resolve().parents[1] / "data"

#: Version of the ``.npz`` layout written by :meth:`ShapeClassifier.save`.
MODEL_FORMAT = 1

#: Range of the coefficient-of-variation features' histogram axis (values above go to the
#: last bin; the largest seen over 20,000 training shapes is 0.59).
CV_RANGE = (0.0, 0.7)

#: Feature-index blocks (one histogram each) of each feature kind.
BLOCKS: dict[str, tuple[tuple[int, ...], ...]] = {
    "paper": ((0, 1),),
    "extended": ((0, 1), (2, 3)),
}

BinSpacing = Literal["sqrt", "linear"]

#: The classifier's default feature set, everywhere in the package (the class, its shipped
#: models, :func:`pointshape.sim.training.train_classifier`, and whole-shape retrieval):
#: ``"extended"`` (99.5 % or more over the paper's 3000 trials, against the paper features'
#: 97 %, whose sphere-like cylinders near h / (2 r) = 1.22 it tells apart).
DEFAULT_FEATURES: FeatureKind = "extended"


def default_model_path(features: FeatureKind = DEFAULT_FEATURES) -> Path:
    """Path of the shipped trained model for a feature kind."""
    check_kind(features)
    return DATA_DIR / f"shape_classifier_{features}.npz"


def _edges(feature: str, bins: int, spacing: str) -> np.ndarray:
    if feature.startswith("e_"):
        lin = np.linspace(0.0, 1.0, bins + 1)
        return lin**2 if spacing == "sqrt" else lin
    return np.linspace(*CV_RANGE, bins + 1)


def _bin_index(values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin of each value; values outside the edges go to the first / last bin."""
    return np.clip(np.searchsorted(edges, values, side="right") - 1, 0, len(edges) - 2)


def _labels_to_int(y) -> np.ndarray:
    arr = np.asarray(y)
    if arr.dtype.kind in "US":
        unknown = sorted(set(arr.tolist()) - set(SHAPE_CLASSES))
        if unknown:
            raise InputError(f"unknown class labels {unknown}: expected {', '.join(SHAPE_CLASSES)}")
        return np.array([SHAPE_CLASSES.index(v) for v in arr.tolist()], dtype=np.int64)
    if arr.dtype.kind not in "iu" or arr.ndim != 1 or not np.isin(arr, (0, 1, 2)).all():
        raise InputError(
            f"y must be class names or indices 0, 1, 2 ({', '.join(SHAPE_CLASSES)}), one per shape"
        )
    return arr.astype(np.int64)


class ShapeClassifier:
    """Bayes classifier of sphere / cylinder / plane from histograms of shape features.

    Parameters
    ----------
    features : {"extended", "paper"}
        Feature set (:func:`~pointshape.primitives.features.eigen_features`);
        :data:`DEFAULT_FEATURES` (``"extended"``, the one whole-shape retrieval uses) by
        default, ``"paper"`` for the paper's two eigenvalue ratios.
    bins : int
        Bins per histogram axis (the paper: 100).
    bin_spacing : {"sqrt", "linear"}
        Edges of the eigenvalue-ratio axes: uniform in sqrt(e) or in e.
    smoothing : float
        Standard deviation, in bins, of the Gaussian blur of each count histogram (0: none).
    alpha : float
        Dirichlet pseudo-count added to every bin (> 0, so no likelihood is zero).
    n_shapes : int
        Provenance, recorded with the model: how many random synthetic shapes
        :func:`pointshape.sim.training.train_classifier` drew (the paper: 20,000).
        :meth:`fit` takes data and draws nothing.
    protocol : ShapeProtocol or dict, optional
        How the training shapes were drawn, recorded with the model; a dict is
        ``ShapeProtocol.to_dict()`` (a loaded model keeps its protocol so).
    random_state : int
        Provenance: seed of the synthetic training shapes.

    Attributes
    ----------
    classes_ : tuple of str
        ``("sphere", "cylinder", "plane")``: the order of every posterior.
    blocks_ : tuple of tuple of int
        Feature indices of each histogram.
    edges_ : list of list of ndarray
        Bin edges of each histogram axis.
    counts_ : list of ndarray, shape (3, bins, bins)
        Training counts per class and bin.
    likelihoods_ : list of ndarray, shape (3, bins, bins)
        Smoothed, normalised :math:`P(\\text{bin} | s)`; each class sums to 1.
    n_shapes_ : int
        Shapes the model was trained on.

    Examples
    --------
    >>> import numpy as np
    >>> from pointshape.primitives import ShapeClassifier
    >>> v = np.random.default_rng(0).normal(size=(500, 3))
    >>> pts = 0.05 * v / np.linalg.norm(v, axis=1, keepdims=True)
    >>> clf = ShapeClassifier.load_default()
    >>> clf.predict(pts)
    'sphere'
    """

    classes_ = SHAPE_CLASSES

    def __init__(
        self,
        features: FeatureKind = DEFAULT_FEATURES,
        *,
        bins: int = 100,
        bin_spacing: BinSpacing = "sqrt",
        smoothing: float = 1.0,
        alpha: float = 1e-3,
        n_shapes: int = 20000,
        protocol: Any = None,
        random_state: int = 0,
    ) -> None:
        self.features = features
        self.bins = bins
        self.bin_spacing = bin_spacing
        self.smoothing = smoothing
        self.alpha = alpha
        self.n_shapes = n_shapes
        self.protocol = protocol
        self.random_state = random_state

    # ------------------------------------------------------------------ fitting
    def protocol_dict(self) -> dict[str, list[float]]:
        """The training protocol as recorded with the model (``ShapeProtocol.to_dict()``).

        The classifier does not draw shapes: :func:`pointshape.sim.training.train_classifier`
        does, and records its protocol here; a classifier fitted on other data records ``{}``.
        """
        proto: Any = self.protocol
        if proto is None:
            return {}
        if hasattr(proto, "to_dict"):
            proto = proto.to_dict()
        if not isinstance(proto, dict):
            raise InputError(
                f"protocol must be a ShapeProtocol or a dict, got {type(self.protocol).__name__}"
            )
        return {str(k): [float(x) for x in v] for k, v in proto.items()}

    def _check_params(self) -> None:
        check_kind(self.features)
        if (
            isinstance(self.bins, bool)
            or not isinstance(self.bins, int | np.integer)
            or not 2 <= self.bins <= 1000
        ):
            raise InputError(f"bins must be an integer in [2, 1000], got {self.bins!r}")
        if self.bin_spacing not in ("sqrt", "linear"):
            raise InputError(f"bin_spacing must be 'sqrt' or 'linear', got {self.bin_spacing!r}")
        if not (np.isfinite(self.smoothing) and self.smoothing >= 0):
            raise InputError(f"smoothing must be >= 0 bins, got {self.smoothing!r}")
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise InputError(f"alpha must be > 0 (a pseudo-count), got {self.alpha!r}")

    def fit(self, clouds, y=None) -> ShapeClassifier:
        """Learn the histograms from labelled point sets.

        Parameters
        ----------
        clouds : iterable of array-like, shape (n_points_i, 3)
            Training shapes (a generator is fine). The paper's training set of random
            synthetic shapes is :func:`pointshape.sim.training.train_classifier`.
        y : array-like, shape (n_shapes,)
            Class of each cloud: names from :attr:`classes_` or indices 0, 1, 2.

        Returns
        -------
        self
        """
        self._check_params()
        if y is None:
            raise InputError("fit(clouds, y) needs the class of each cloud")
        X = np.array([eigen_features(c, self.features, covariance=False) for c in clouds])
        return self.fit_features(X, y)

    def fit_features(self, X: np.typing.ArrayLike, y: np.typing.ArrayLike) -> ShapeClassifier:
        """Learn the histograms from precomputed features.

        Parameters
        ----------
        X : array-like, shape (n_shapes, n_features)
            :func:`~pointshape.primitives.features.eigen_features` of each shape.
        y : array-like, shape (n_shapes,)
            Class names or indices.

        Returns
        -------
        self
        """
        from scipy.ndimage import gaussian_filter

        self._check_params()
        n_feat = len(FEATURE_NAMES[self.features])
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != n_feat:
            raise InputError(
                f"Expected X of shape (n_shapes, {n_feat}) for features {self.features!r}, "
                f"got shape {X.shape}"
            )
        y = _labels_to_int(y)
        if y.shape[0] != X.shape[0]:
            raise InputError(f"X has {X.shape[0]} rows but y has {y.shape[0]} labels")
        if not np.isfinite(X).all():
            raise InputError("X contains NaN or inf (degenerate training shapes?)")
        missing = [SHAPE_CLASSES[c] for c in range(3) if not (y == c).any()]
        if missing:
            raise InputError(f"no training shapes of class {', '.join(missing)}")
        names = FEATURE_NAMES[self.features]
        self.blocks_ = BLOCKS[self.features]
        self.edges_ = [
            [_edges(names[k], self.bins, self.bin_spacing) for k in blk] for blk in self.blocks_
        ]
        self.counts_, self.likelihoods_ = [], []
        for blk, edges in zip(self.blocks_, self.edges_, strict=True):
            idx = tuple(_bin_index(X[:, k], e) for k, e in zip(blk, edges, strict=True))
            shape = tuple(len(e) - 1 for e in edges)
            counts = np.zeros((3, *shape), dtype=np.int64)
            np.add.at(counts, (y, *idx), 1)
            self.counts_.append(counts)
            self.likelihoods_.append(self._likelihood(counts, gaussian_filter))
        self.n_shapes_ = int(X.shape[0])
        return self

    def _likelihood(self, counts: np.ndarray, gaussian_filter) -> np.ndarray:
        out = np.empty(counts.shape)
        for c in range(counts.shape[0]):
            h = counts[c].astype(np.float64)
            if self.smoothing > 0:
                h = gaussian_filter(h, self.smoothing, mode="nearest")
            h = h + self.alpha
            out[c] = h / h.sum()
        return out

    # --------------------------------------------------------------- prediction
    def _check_fitted(self) -> None:
        if not hasattr(self, "likelihoods_"):
            raise InputError("ShapeClassifier is not fitted: call fit() or load a model first")

    def predict_proba_features(self, X: np.typing.ArrayLike) -> np.ndarray:
        """Posterior :math:`P(s | x)` (eq. 6, uniform priors) of precomputed features.

        Parameters
        ----------
        X : array-like, shape (n_features,) or (n_shapes, n_features)

        Returns
        -------
        posterior : ndarray, shape (3,) or (n_shapes, 3)
            Over :attr:`classes_`; each row sums to 1.
        """
        self._check_fitted()
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 1
        X2 = np.atleast_2d(X)
        n_feat = len(FEATURE_NAMES[self.features])
        if X2.ndim != 2 or X2.shape[1] != n_feat:
            raise InputError(f"Expected features of length {n_feat}, got shape {X.shape}")
        if not np.isfinite(X2).all():
            raise InputError("features contain NaN or inf")
        log_like = np.zeros((X2.shape[0], 3))
        for blk, edges, like in zip(self.blocks_, self.edges_, self.likelihoods_, strict=True):
            idx = tuple(_bin_index(X2[:, k], e) for k, e in zip(blk, edges, strict=True))
            log_like += np.log(like[(slice(None), *idx)].T)
        # Bayes' rule with uniform priors, in log space for stability.
        log_like -= log_like.max(axis=1, keepdims=True)
        post = np.exp(log_like)
        post /= post.sum(axis=1, keepdims=True)
        return post[0] if single else post

    def block_support(self, X: np.typing.ArrayLike, factor: float = 10.0) -> np.ndarray:
        """Whether features fall, histogram by histogram, where some training shape fell.

        A feature vector is outside a histogram's support when every class's likelihood in
        its bin is below ``factor`` times that class's smoothing floor
        :math:`\\alpha / (N_s + \\alpha B)`: no training shape of any class came near it,
        so that histogram leaves the posterior as it was (the uniform prior if it is the only
        one). Real clouds with outliers or clutter, and surface patches, often land there.

        Parameters
        ----------
        X : array-like, shape (n_features,) or (n_shapes, n_features)
        factor : float

        Returns
        -------
        inside : ndarray of bool, shape (n_blocks,) or (n_shapes, n_blocks)
            One column per histogram (:attr:`blocks_`).
        """
        self._check_fitted()
        X = np.asarray(X, dtype=np.float64)
        X2 = np.atleast_2d(X)
        cols = []
        for blk, edges, like, counts in zip(
            self.blocks_, self.edges_, self.likelihoods_, self.counts_, strict=True
        ):
            n_bins = np.prod(counts.shape[1:])
            floor = self.alpha / (counts.reshape(3, -1).sum(1) + self.alpha * n_bins)
            idx = tuple(_bin_index(X2[:, k], e) for k, e in zip(blk, edges, strict=True))
            vals = like[(slice(None), *idx)].T  # (n, 3)
            cols.append((vals > factor * floor).any(axis=1))
        inside = np.column_stack(cols)
        return inside[0] if X.ndim == 1 else inside

    def unseen_features(self, X: np.typing.ArrayLike) -> list[str]:
        """Names of the features of one vector whose histogram has not seen it (see
        :meth:`block_support`); empty when the vector is inside every histogram."""
        inside = self.block_support(np.asarray(X, dtype=np.float64).reshape(-1))
        names = FEATURE_NAMES[self.features]
        return [
            names[k] for blk, ok in zip(self.blocks_, inside, strict=True) if not ok for k in blk
        ]

    def predict_proba(self, points) -> np.ndarray:
        """Posterior over :attr:`classes_` of one point set, or of each of a list.

        Parameters
        ----------
        points : array-like, shape (n_points, 3), or a list of such arrays

        Returns
        -------
        posterior : ndarray, shape (3,), or (n_clouds, 3) for a list

        Raises
        ------
        InputError
            Too few points, NaN, identical or collinear points (see
            :func:`~pointshape.primitives.features.eigen_features`).
        """
        self._check_fitted()
        if _is_list_of_clouds(points):
            X = np.array([eigen_features(p, self.features, covariance=False) for p in points])
            return self.predict_proba_features(X.reshape(len(points), -1))
        return self.predict_proba_features(eigen_features(points, self.features, covariance=False))

    def predict(self, points):
        """Most probable class name of one point set (str), or of each of a list (list)."""
        post = self.predict_proba(points)
        if post.ndim == 1:
            return self.classes_[int(post.argmax())]
        return [self.classes_[int(i)] for i in post.argmax(axis=1)]

    # ---------------------------------------------------------------- storage
    def save(self, path: str | Path) -> Path:
        """Write the model as ``.npz`` (no pickled objects), atomically."""
        import io

        from pointshape.io.outdir import atomic_write_bytes

        self._check_fitted()
        proto = self.protocol_dict()

        arrays: dict[str, np.ndarray] = {
            "format": np.array(MODEL_FORMAT),
            "features": np.array(self.features),
            "classes": np.array(self.classes_),
            "bins": np.array(self.bins),
            "bin_spacing": np.array(self.bin_spacing),
            "smoothing": np.array(float(self.smoothing)),
            "alpha": np.array(float(self.alpha)),
            "n_shapes": np.array(self.n_shapes_),
            "random_state": np.array(self.random_state),
            "protocol": np.array(json.dumps(proto)),
            "n_blocks": np.array(len(self.blocks_)),
        }
        for b, (blk, edges) in enumerate(zip(self.blocks_, self.edges_, strict=True)):
            arrays[f"block{b}_features"] = np.array(blk)
            arrays[f"block{b}_counts"] = self.counts_[b]
            arrays[f"block{b}_likelihood"] = self.likelihoods_[b]
            for a, e in enumerate(edges):
                arrays[f"block{b}_edges{a}"] = e
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        path = Path(path)
        atomic_write_bytes(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | Path) -> ShapeClassifier:
        """Read a model written by :meth:`save`.

        Raises
        ------
        DataFormatError
            Missing file, not an ``.npz``, or a key missing or malformed.
        """
        path = Path(path)
        if not path.is_file():
            raise DataFormatError("classifier model not found", path=path)
        try:
            zf = zipfile.ZipFile(path)
        except (OSError, zipfile.BadZipFile, ValueError) as exc:
            raise DataFormatError(f"not a classifier .npz file ({exc})", path=path) from None
        with zf:
            data = _NpzReader(zf, path)
            try:
                clf = cls._from_arrays(data, path)
            except KeyError as exc:
                raise DataFormatError(
                    f"classifier model lacks key {exc.args[0]!r}", path=path
                ) from None
            except (InputError, TypeError, ValueError) as exc:
                if isinstance(exc, DataFormatError):
                    raise
                raise DataFormatError(f"malformed classifier model: {exc}", path=path) from None
        return clf

    @classmethod
    def _from_arrays(cls, data: _NpzReader, path: Path) -> ShapeClassifier:
        if int(data["format"]) != MODEL_FORMAT:
            raise DataFormatError(
                f"model format {int(data['format'])}, expected {MODEL_FORMAT}", path=path
            )
        proto = json.loads(str(data["protocol"]))
        if not isinstance(proto, dict) or not all(
            isinstance(v, list) and len(v) == 2 for v in proto.values()
        ):
            raise DataFormatError(f"malformed protocol {proto!r}", path=path)
        clf = cls(
            str(data["features"]),
            bins=int(data["bins"]),
            bin_spacing=str(data["bin_spacing"]),
            smoothing=float(data["smoothing"]),
            alpha=float(data["alpha"]),
            n_shapes=int(data["n_shapes"]),
            protocol=proto,
            random_state=int(data["random_state"]),
        )
        clf._check_params()
        if tuple(str(c) for c in data["classes"]) != SHAPE_CLASSES:
            raise DataFormatError(
                f"classes {data['classes'].tolist()}, expected {list(SHAPE_CLASSES)}", path=path
            )
        n_blocks = int(data["n_blocks"])
        if n_blocks != len(BLOCKS[clf.features]):
            raise DataFormatError(
                f"{n_blocks} histogram blocks, expected {len(BLOCKS[clf.features])} for "
                f"features {clf.features!r}",
                path=path,
            )
        clf.blocks_ = tuple(
            tuple(int(i) for i in data[f"block{b}_features"]) for b in range(n_blocks)
        )
        if clf.blocks_ != BLOCKS[clf.features]:
            raise DataFormatError(
                f"histogram blocks {clf.blocks_} do not match features {clf.features!r}",
                path=path,
            )
        clf.edges_ = [
            [data[f"block{b}_edges{a}"] for a in range(len(blk))]
            for b, blk in enumerate(clf.blocks_)
        ]
        for b, edges in enumerate(clf.edges_):
            for a, e in enumerate(edges):
                if e.ndim != 1 or e.size < 2 or not np.isfinite(e).all():
                    raise DataFormatError(
                        f"block{b}_edges{a}: expected at least 2 finite bin edges, got shape "
                        f"{e.shape}" + ("" if np.isfinite(e).all() else " with NaN or inf"),
                        path=path,
                    )
                if not (np.diff(e) > 0).all():
                    raise DataFormatError(
                        f"block{b}_edges{a}: bin edges are not strictly increasing", path=path
                    )
        want = [(3, *(len(e) - 1 for e in edges)) for edges in clf.edges_]
        clf.counts_ = [data.get(f"block{b}_counts", want[b]) for b in range(n_blocks)]
        clf.likelihoods_ = [data.get(f"block{b}_likelihood", want[b]) for b in range(n_blocks)]
        for b in range(n_blocks):
            if clf.likelihoods_[b].shape != want[b] or clf.counts_[b].shape != want[b]:
                raise DataFormatError(
                    f"histogram {b} has shape {clf.likelihoods_[b].shape}, expected {want[b]}",
                    path=path,
                )
            for key, arr in (("counts", clf.counts_[b]), ("likelihood", clf.likelihoods_[b])):
                if not np.issubdtype(arr.dtype, np.number) or not np.isfinite(arr).all():
                    raise DataFormatError(
                        f"block{b}_{key}: expected finite numbers (found NaN, inf or no number)",
                        path=path,
                    )
                if (arr < 0).any():
                    raise DataFormatError(
                        f"block{b}_{key}: expected non-negative values, found negative ones",
                        path=path,
                    )
            sums = clf.likelihoods_[b].reshape(3, -1).sum(axis=1)
            if not np.allclose(sums, 1.0, rtol=0, atol=1e-6):
                raise DataFormatError(
                    f"block{b}_likelihood: each class's histogram must be normalised (sum 1), "
                    f"sums are {np.round(sums, 6).tolist()}",
                    path=path,
                )
        clf.n_shapes_ = int(data["n_shapes"])
        return clf

    @classmethod
    def load_default(cls, features: FeatureKind = DEFAULT_FEATURES) -> ShapeClassifier:
        """The shipped model trained on 20,000 synthetic shapes (cached after the first call)."""
        return _load_default_cached(check_kind(features))

    def __repr__(self) -> str:
        fitted = f", n_shapes_={self.n_shapes_}" if hasattr(self, "n_shapes_") else ""
        return f"ShapeClassifier(features={self.features!r}{fitted})"


class _NpzReader:
    """Read single arrays of an ``.npz`` on demand, refusing oversized ones from their header.

    ``np.load`` on an ``.npz`` reads whichever member is indexed, whatever size its header
    declares; here each needed member's header is read first and an array past the
    ``model_bytes`` limit (or with an unexpected shape) is refused before its data is read.
    Members the model does not need are never read.
    """

    def __init__(self, zf: zipfile.ZipFile, path: Path) -> None:
        self._zf = zf
        self._path = path
        self._names = set(zf.namelist())

    def _member(self, key: str) -> str:
        name = f"{key}.npy"
        if name not in self._names:
            raise KeyError(key)
        return name

    def get(self, key: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
        from pointshape import limits

        name = self._member(key)
        try:
            with self._zf.open(name) as fh:
                version = np.lib.format.read_magic(fh)
                read_header = (
                    np.lib.format.read_array_header_1_0
                    if version == (1, 0)
                    else np.lib.format.read_array_header_2_0
                )
                got, _, dtype = read_header(fh)
            if dtype.kind not in "biufU":
                raise DataFormatError(
                    f"{key}: array of dtype {dtype}, expected numbers or text", path=self._path
                )
            if shape is not None and tuple(got) != shape:
                raise DataFormatError(
                    f"{key}: array of shape {tuple(got)}, expected {shape}", path=self._path
                )
            nbytes = int(np.prod(got, dtype=np.float64)) * dtype.itemsize
            limits.check("model_bytes", nbytes, f"the array {key} {tuple(got)}", path=self._path)
            with self._zf.open(name) as fh:
                return np.lib.format.read_array(fh, allow_pickle=False)
        except DataFormatError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            # empty, truncated or corrupt members raise EOFError / BadZipFile / zlib.error
            raise DataFormatError(
                f"not a classifier .npz file ({key}: {exc})", path=self._path
            ) from None

    def __getitem__(self, key: str) -> np.ndarray:
        return self.get(key)


@lru_cache(maxsize=4)
def _load_default_cached(features: str) -> ShapeClassifier:
    path = default_model_path(features)
    if not path.is_file():
        raise DataFormatError(
            f"the shipped {features!r} model is missing; rebuild it with "
            f"`pointshape train-classifier --features {features} --out {path}`",
            path=path,
        )
    return ShapeClassifier.load(path)


def _is_list_of_clouds(points) -> bool:
    if isinstance(points, np.ndarray):
        return False
    if isinstance(points, list | tuple) and points:
        first = points[0]
        return (
            isinstance(first, np.ndarray)
            and first.ndim == 2
            or (
                isinstance(first, list | tuple)
                and bool(first)
                and isinstance(first[0], list | tuple)
            )
        )
    return False
