"""The stereo rig, as the calibration package has always exported it.

The type lives at the ground of the house, :mod:`pointshape.rig` (:class:`StereoRig`); its
files (rig JSON, device config YAML) are read and written by :mod:`pointshape.io.rig`.
This module re-exports both so that ``from pointshape.calibration.rig import StereoRig,
load_rig`` keeps working.
"""

from pointshape.io.rig import RigConfig, load_rig, read_rig_json, write_rig_json
from pointshape.rig import Rectification, StereoRig, as_rig, matrix_about_y

__all__ = [
    "Rectification",
    "RigConfig",
    "StereoRig",
    "as_rig",
    "load_rig",
    "matrix_about_y",
    "read_rig_json",
    "write_rig_json",
]
