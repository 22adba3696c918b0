"""Basic shapes: features, the Bayes histogram classifier, covariance matching, fitting.

Public API (re-exported here)::

    from pointshape.primitives import ShapeClassifier, eigen_features, match_all, retrieve_shapes
    prims = retrieve_shapes(points).primitives   # whole spheres, cylinders, planes
    clf = ShapeClassifier.load_default(features="extended")
    clf.predict_proba(points)           # (3,) posterior over clf.classes_
    match_all(np.cov(points.T, bias=True))  # {"sphere": CovarianceMatch, ...}: d_Psi, R, scale
"""

from pointshape.primitives.classifier import (
    DEFAULT_FEATURES,
    ShapeClassifier,
    default_model_path,
)
from pointshape.primitives.features import (
    FEATURE_NAMES,
    MIN_POINTS,
    eigen_features,
    features_of_many,
    segment_features,
)
from pointshape.primitives.matching import (
    SHAPES,
    CovarianceMatch,
    forstner_distance,
    ideal_covariance,
    match_all,
    match_covariance,
)

__all__ = [
    "DEFAULT_FEATURES",
    "FEATURE_NAMES",
    "MIN_POINTS",
    "SHAPES",
    "CovarianceMatch",
    "ShapeClassifier",
    "default_model_path",
    "eigen_features",
    "features_of_many",
    "forstner_distance",
    "ideal_covariance",
    "match_all",
    "match_covariance",
    "segment_features",
]

# Geometric fitting, merging and whole-shape retrieval (another module's owner).
from pointshape.primitives.fitting import fit_cylinder, fit_plane, fit_sphere  # noqa: E402
from pointshape.primitives.model import Primitive  # noqa: E402
from pointshape.primitives.retrieval import ShapeRetrieval, retrieve_shapes  # noqa: E402

__all__ += [
    "Primitive",
    "ShapeRetrieval",
    "fit_cylinder",
    "fit_plane",
    "fit_sphere",
    "retrieve_shapes",
]
