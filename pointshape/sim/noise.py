"""Tracker error model of the simulator (Polhemus Liberty, paper section III-A).

The paper: "Performing a linear movement of 10 cm per second the sensor leads to
0.0221 cm of error. It is roughly a linear scaling so that 100 cm per second is
about 2 mm of error." We model the position error of one sample as isotropic
Gaussian white noise whose 3-D RMS grows linearly with the sensor's speed on
top of a static floor (the Liberty's static accuracy, about 0.8 mm RMS):

.. math::

    e_{rms}(v) = \\sqrt{e_0^2 + (k v)^2}, \\qquad
    \\sigma_{axis}(v) = e_{rms}(v) / \\sqrt{3}

with :math:`e_0` = ``floor_rms_m`` = 0.8 mm (3-D RMS, i.e. 0.46 mm per axis) and
:math:`k` = ``rms_per_speed_s`` = 0.0221 cm / (10 cm/s) = 2.21e-3 s (3-D RMS
metres of error per m/s of speed, i.e. 1.28e-3 s per axis). The two parts are
independent, so their variances add. Orientation noise is a small random
rotation about a Gaussian rotation vector (``orientation_std_deg`` per axis; the
device's resolution is 0.0012 deg, its accuracy about 0.15 deg).

The errors are white (independent between samples): the paper gives no
temporal structure, and white noise keeps the statistics easy to check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pointshape.errors import InputError

#: 3-D RMS static error floor (m).
FLOOR_RMS_M = 8e-4
#: 3-D RMS error per unit speed (m per m/s = s): 0.0221 cm at 10 cm/s.
RMS_PER_SPEED_S = 2.21e-3
#: Per-axis standard deviation of the orientation noise (degrees).
ORIENTATION_STD_DEG = 0.2


def _check_speed(speed: np.typing.ArrayLike) -> np.ndarray:
    v = np.asarray(speed, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise InputError("speed contains NaN or inf")
    if np.any(v < 0):
        raise InputError(f"Expected speeds >= 0 (m/s), got minimum {float(v.min()):g}")
    return v


def tracker_error_rms(
    speed: np.typing.ArrayLike,
    floor_rms_m: float = FLOOR_RMS_M,
    rms_per_speed_s: float = RMS_PER_SPEED_S,
) -> np.ndarray:
    """3-D RMS position error (m) of a sensor moving at ``speed`` (m/s).

    Parameters
    ----------
    speed : array-like, shape (n,)
        Sensor speed, m/s.
    floor_rms_m : float
        Static floor :math:`e_0` (3-D RMS, m).
    rms_per_speed_s : float
        Slope :math:`k` (3-D RMS metres per m/s).

    Returns
    -------
    rms : ndarray, shape (n,)
        :math:`\\sqrt{e_0^2 + (k v)^2}`.
    """
    v = _check_speed(speed)
    if floor_rms_m < 0 or rms_per_speed_s < 0:
        raise InputError(
            f"Expected non-negative noise parameters, got floor_rms_m={floor_rms_m},"
            f" rms_per_speed_s={rms_per_speed_s}"
        )
    return np.sqrt(floor_rms_m**2 + (rms_per_speed_s * v) ** 2)


def tracker_error_std(
    speed: np.typing.ArrayLike,
    floor_rms_m: float = FLOOR_RMS_M,
    rms_per_speed_s: float = RMS_PER_SPEED_S,
) -> np.ndarray:
    """Per-axis standard deviation (m) of the position error: ``tracker_error_rms / sqrt(3)``."""
    return tracker_error_rms(speed, floor_rms_m, rms_per_speed_s) / math.sqrt(3.0)


@dataclass(frozen=True)
class TrackerNoise:
    """The tracker error model with its parameters.

    Parameters
    ----------
    floor_rms_m : float
        Static floor, 3-D RMS (m); per axis it is ``floor_rms_m / sqrt(3)``.
    rms_per_speed_s : float
        3-D RMS error per m/s of sensor speed (m per m/s).
    orientation_std_deg : float
        Per-axis standard deviation of the rotation-vector noise (degrees).

    Examples
    --------
    >>> import numpy as np
    >>> noise = TrackerNoise()
    >>> round(float(noise.rms(np.array([1.0]))[0]) * 1000, 3)  # 3-D RMS in mm at 1 m/s
    2.35
    """

    floor_rms_m: float = FLOOR_RMS_M
    rms_per_speed_s: float = RMS_PER_SPEED_S
    orientation_std_deg: float = ORIENTATION_STD_DEG

    def __post_init__(self) -> None:
        for name in ("floor_rms_m", "rms_per_speed_s", "orientation_std_deg"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0:
                raise InputError(f"Expected {name} >= 0, got {v!r}")

    def rms(self, speed: np.typing.ArrayLike) -> np.ndarray:
        """3-D RMS position error (m) at each speed (m/s)."""
        return tracker_error_rms(speed, self.floor_rms_m, self.rms_per_speed_s)

    def std(self, speed: np.typing.ArrayLike) -> np.ndarray:
        """Per-axis position error standard deviation (m) at each speed (m/s)."""
        return tracker_error_std(speed, self.floor_rms_m, self.rms_per_speed_s)

    def sample_positions(self, speed: np.typing.ArrayLike, rng: np.random.Generator) -> np.ndarray:
        """Position errors, shape (n, 3), for sensors moving at ``speed`` (shape (n,), m/s)."""
        sigma = self.std(speed)
        return rng.normal(size=(sigma.shape[0], 3)) * sigma[:, None]

    def sample_rotations(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Small random rotations, shape (n, 3, 3), to right-multiply sensor2world by."""
        rotvec = rng.normal(scale=math.radians(self.orientation_std_deg), size=(int(n), 3))
        return Rotation.from_rotvec(rotvec).as_matrix()
