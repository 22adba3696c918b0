"""Probabilistic occupancy maps from touch and stereo, Bayesian fusion, surface meshes.

The paper's section V: one map per sensor, then a global map by Bayesian filtering.

>>> from pointshape.fusion import GridSpec, stereo_map, touch_map, fuse, extract_surface
>>> spec = GridSpec.from_roi(roi_min, roi_max, voxel_size=0.002)        # doctest: +SKIP
>>> fused = fuse([touch_map(contacts, swept, spec), stereo_map(rays, spec)])  # doctest: +SKIP
>>> vertices, triangles = extract_surface(fused)                          # doctest: +SKIP

See docs/fusion.md for the sensor models and the independent-sensors assumption.
"""

from pointshape.fusion._export import (
    read_occupancy_npz,
    write_map_mesh,
    write_occupancy_bt,
    write_occupancy_npz,
    write_occupied_ply,
)
from pointshape.fusion._fuse import extract_surface, fuse, smooth_log_odds
from pointshape.fusion._grid import (
    MAX_VOXELS,
    GridSpec,
    OccupancyMap,
    OccupancyParams,
    log_odds,
    probability,
    roi_from_points,
)
from pointshape.fusion._models import StereoModel, TouchModel, stereo_map, touch_map

__all__ = [
    "MAX_VOXELS",
    "GridSpec",
    "OccupancyMap",
    "OccupancyParams",
    "StereoModel",
    "TouchModel",
    "extract_surface",
    "fuse",
    "log_odds",
    "probability",
    "read_occupancy_npz",
    "roi_from_points",
    "smooth_log_odds",
    "stereo_map",
    "touch_map",
    "write_map_mesh",
    "write_occupancy_bt",
    "write_occupancy_npz",
    "write_occupied_ply",
]
