"""pointshape: object shape retrieval from grasp exploration.

The names below are the Python API (array in, array out); they are imported on
first use so that ``import pointshape`` stays cheap::

    import pointshape
    rec = pointshape.read_tracker("datasets/wine_bottle/recording.txt", units="cm",
                                  sample_rate_hz=15)
    pcd = pointshape.recording_to_cloud(rec, sensor_offset_m=[0, 0, 0.006])
    shapes = pointshape.retrieve_shapes(pcd.point.positions.numpy())
    for prim in shapes.primitives:
        print(prim.to_json()["type"], prim.to_json()["radius"])
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "read_tracker": "pointshape.io.tracker",
    "TrackerRecording": "pointshape.io.recording",
    "read_cloud": "pointshape.io.clouds",
    "write_cloud": "pointshape.io.clouds",
    "recording_to_cloud": "pointshape.sources.tactile",
    "contact_points": "pointshape.sources.tactile",
    "MDLGaussianMixture": "pointshape.segmentation",
    "mixture_outliers": "pointshape.segmentation",
    "ShapeClassifier": "pointshape.primitives",
    "match_all": "pointshape.primitives",
    "retrieve_shapes": "pointshape.primitives",
    "fit_sphere": "pointshape.primitives",
    "fit_cylinder": "pointshape.primitives",
    "fit_plane": "pointshape.primitives",
    "Primitive": "pointshape.primitives",
    "load_pipeline": "pointshape.pipeline",
    "run_pipeline": "pointshape.pipeline",
    "PointshapeError": "pointshape.errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pointshape' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
