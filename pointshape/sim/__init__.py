"""Simulation: objects made of primitives, grasp-exploration traces, tracker noise.

Public API (re-exported here)::

    from pointshape.sim import load_object, simulate_exploration, write_simulation
    obj = load_object("configs/objects/wine_bottle.yaml")
    sim = simulate_exploration(obj, duration_s=60, rate_hz=15, sensor_offset_m=0.006, seed=0)
    write_simulation("out/wine_bottle", sim, units="cm")   # recording.txt + truth.json

``sim.stereo`` and ``sim.training`` (stereo rendering, synthetic training
shapes) are separate modules.
"""

from pointshape.sim.exploration import (
    FINGERS,
    INDEX,
    OUTLIER_THRESHOLD_M,
    PHASE_NAMES,
    THUMB,
    Simulation,
    contact_shares,
    sensor_rotation,
    simulate_exploration,
)
from pointshape.sim.noise import TrackerNoise, tracker_error_rms, tracker_error_std
from pointshape.sim.objects import (
    Box,
    Cylinder,
    Frustum,
    ObjectConfig,
    Plane,
    Primitive,
    SimObject,
    Sphere,
    TorusSegment,
    load_object,
    object_from_mapping,
    object_from_truth,
    primitive_from_truth,
    resolve_object,
)
from pointshape.sim.writer import write_simulation

__all__ = [
    "FINGERS",
    "INDEX",
    "OUTLIER_THRESHOLD_M",
    "PHASE_NAMES",
    "THUMB",
    "Box",
    "Cylinder",
    "Frustum",
    "ObjectConfig",
    "Plane",
    "Primitive",
    "SimObject",
    "Simulation",
    "Sphere",
    "TorusSegment",
    "TrackerNoise",
    "contact_shares",
    "load_object",
    "object_from_mapping",
    "object_from_truth",
    "primitive_from_truth",
    "resolve_object",
    "sensor_rotation",
    "simulate_exploration",
    "tracker_error_rms",
    "tracker_error_std",
    "write_simulation",
]
