"""Segmentation of point traces: Gaussian mixtures with MDL order selection, outliers.

Public API
----------
MDLGaussianMixture
    Gaussian mixture by EM with Bouman's agglomerative MDL order selection.
mixture_outliers
    Boolean outlier mask from a fitted mixture (low likelihood, low membership,
    light and sparse components).
foreground_mask
    The points of a range scan in front of its first empty depth gap (data-derived crop).
component_density
    Areal density (points per squared RMS radius) of each component.
n_mixture_parameters, max_components, min_samples_for, mdl_criterion
    The bookkeeping behind the MDL criterion and the K0 cap.
"""

from pointshape.segmentation.depth import foreground_mask
from pointshape.segmentation.mdl_gmm import (
    MDLGaussianMixture,
    max_components,
    mdl_criterion,
    min_samples_for,
    n_mixture_parameters,
)
from pointshape.segmentation.outliers import component_density, mixture_outliers

__all__ = [
    "MDLGaussianMixture",
    "component_density",
    "foreground_mask",
    "max_components",
    "mdl_criterion",
    "min_samples_for",
    "mixture_outliers",
    "n_mixture_parameters",
]
