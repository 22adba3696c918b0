"""The in-memory form of a tracker recording, shared by every tracker reader and writer."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class TrackerRecording:
    """Sensor samples of one recording, in the tracker frame, in metres.

    One row per (frame, station) sample, ordered by time then station.

    Attributes
    ----------
    station : ndarray of int, shape (n,)
        Station (sensor) number, 1-based as the device numbers them.
    position : ndarray of float64, shape (n, 3)
        Sensor position in the tracker frame, metres.
    euler_deg : ndarray of float64, shape (n, 3)
        Sensor orientation as Polhemus Euler angles (azimuth, elevation, roll),
        degrees; ``frames.matrix_from_euler_zyx(euler_deg, degrees=True)`` maps
        sensor axes to tracker axes.
    time : ndarray of float64, shape (n,)
        Seconds since the first frame.
    frame : ndarray of int, shape (n,)
        Frame index (samples of all stations taken at the same instant share it).
    source : Path or None
        File it was read from.
    n_skipped : int
        Lines or records skipped with ``on_error="skip"``.
    skipped_lines : list of int
        Line numbers (1-based) or byte offsets of what was skipped (the first ones).
    """

    station: np.ndarray
    position: np.ndarray
    euler_deg: np.ndarray
    time: np.ndarray
    frame: np.ndarray
    source: Path | None = None
    n_skipped: int = 0
    skipped_lines: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.station.shape[0])

    @property
    def stations(self) -> list[int]:
        """Distinct station numbers, sorted."""
        return sorted(int(s) for s in np.unique(self.station))

    def of_station(self, station: int) -> TrackerRecording:
        """The samples of one station only."""
        m = self.station == station
        return TrackerRecording(
            self.station[m],
            self.position[m],
            self.euler_deg[m],
            self.time[m],
            self.frame[m],
            self.source,
        )
