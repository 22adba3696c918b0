"""Scores of reconstructions against the simulator's truth.

Completeness and accuracy of meshes and point sets, and the calibration (Brier score,
expected calibration error) of occupancy probabilities, against the true shape rebuilt
from a simulator ``truth.json`` (:mod:`pointshape.sim.objects`). This package does not
import :mod:`pointshape.fusion`: the scores do not share the code they score.

::

    from pointshape.evaluation import load_truth, evaluate_run
    truth = load_truth("datasets/wine_bottle/truth.json")
    report = evaluate_run("/tmp/wb", truth)       # {tactile,stereo,fused}_{mesh.ply,occupancy.npz}
    report["maps"]["fused"]["mesh"]["completeness"]

See ``docs/evaluation.md`` for the definitions.
"""

from pointshape.evaluation._baselines import poisson_mesh, run_roi, score_baselines
from pointshape.evaluation._run import MAP_NAMES, evaluate_run, read_mesh_file, read_occupancy
from pointshape.evaluation._scores import (
    COMPLETENESS_THRESHOLD_M,
    ECE_BINS,
    NEAR_MARGIN_M,
    SUPPORT_CLEARANCE_M,
    accuracy,
    calibration,
    near_mask,
    score_mesh,
    score_occupancy,
    score_points,
)
from pointshape.evaluation._stereo import (
    MATCHERS,
    evaluate_pair,
    pair_disparity,
    stereo_depth_errors,
)
from pointshape.evaluation._truth import (
    TrueShape,
    load_truth,
    mesh_distance,
    sample_mesh,
    surface_mesh,
    true_shape,
)

__all__ = [
    "COMPLETENESS_THRESHOLD_M",
    "ECE_BINS",
    "MAP_NAMES",
    "MATCHERS",
    "NEAR_MARGIN_M",
    "SUPPORT_CLEARANCE_M",
    "TrueShape",
    "accuracy",
    "calibration",
    "evaluate_pair",
    "evaluate_run",
    "load_truth",
    "mesh_distance",
    "near_mask",
    "pair_disparity",
    "poisson_mesh",
    "read_mesh_file",
    "read_occupancy",
    "run_roi",
    "sample_mesh",
    "score_baselines",
    "score_mesh",
    "score_occupancy",
    "score_points",
    "stereo_depth_errors",
    "surface_mesh",
    "true_shape",
]
