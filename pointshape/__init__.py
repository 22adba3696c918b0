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


#: The two Open3D builds: one import folder (``open3d``), two distribution names.
OPEN3D_BUILDS = ("open3d", "open3d-cpu")


def check_open3d_builds(warn: bool = False) -> int:
    """0 if at most one Open3D build is installed; else say so (on stderr, or as a warning
    with ``warn=True``) and return 1.

    ``open3d`` and ``open3d-cpu`` install into the same ``open3d`` folder: with both, the
    files of one overwrite the other's and uninstalling either breaks the other.
    """
    import importlib.util
    from pathlib import Path

    # cheap (no import of open3d, no metadata scan): the dist-info folders beside the
    # package folder, where pip puts them
    spec = importlib.util.find_spec("open3d")
    if spec is None or not spec.submodule_search_locations:
        return 0
    site = Path(next(iter(spec.submodule_search_locations))).parent
    found = [
        d.name.removesuffix(".dist-info")
        for pattern in ("open3d-*.dist-info", "open3d_cpu-*.dist-info")
        for d in sorted(site.glob(pattern))
    ]
    if len(found) < 2:
        return 0
    message = (
        f"both Open3D builds are installed ({', '.join(found)}); they share one import "
        "folder, so keep exactly one: pip uninstall -y open3d open3d-cpu, then "
        "pip install open3d-cpu (or open3d)"
    )
    if warn:
        import warnings

        warnings.warn(message, RuntimeWarning, stacklevel=2)
    else:
        import sys

        print(f"error: {message}", file=sys.stderr)
    return 1


check_open3d_builds(warn=True)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pointshape' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
