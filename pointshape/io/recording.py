"""The in-memory form of a tracker recording, shared by every tracker reader and writer."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Largest station number (the Liberty's binary header holds it in one byte).
MAX_STATION = 255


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


# --- the row checks every tracker reader shares ---------------------------------------------


def station_label(s: int, names: Mapping[int, str] | None) -> str:
    """``"1 (thumb)"`` for a station with a name in ``names``, else ``"1"``."""
    name = names.get(s, "") if names else ""
    return f"{s} ({name})" if name else str(s)


def bad_station_rows(
    station: np.ndarray, values: np.ndarray, stations: Mapping[int, str] | None
) -> np.ndarray:
    """Mask of tracker rows with a problem: a station that is not a whole number in
    1..:data:`MAX_STATION` (or not one of ``stations``), or a value that is not finite.

    Vectorised :func:`station_row_problem`; ``station`` may be float (a CSV column).
    """
    station = np.asarray(station)
    bad = ~np.isfinite(values).all(axis=1)
    with np.errstate(invalid="ignore"):
        bad |= (station != np.round(station)) | (station < 1) | (station > MAX_STATION)
        if stations is not None:
            bad |= ~np.isin(station, np.fromiter(stations, dtype=np.float64))
    return bad


def station_row_problem(
    station: float,
    values: np.ndarray,
    labels: Sequence[str],
    stations: Mapping[int, str] | None,
    bad_station: str,
) -> str | None:
    """What is wrong with one tracker row (``None`` if nothing): the one message source.

    Parameters
    ----------
    station : float
    values : ndarray, shape (k,)
    labels : sequence of str, length k
        How each value is named in the message (``"field 3 (y)"``, ``"column 'y'"``).
    stations : mapping of int to str, optional
        The stations the device config expects.
    bad_station : str
        Message template for a station out of range, with ``{s}`` and ``{max}``.
    """
    if station != round(station) or not 1 <= station <= MAX_STATION:
        return bad_station.format(s=f"{station:g}", max=MAX_STATION)
    if stations is not None and int(station) not in stations:
        known = ", ".join(station_label(s, stations) for s in sorted(stations))
        return f"unknown station {int(station)}: the device config has stations {known}"
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        j = int(bad[0])
        return f"{labels[j]} is {values[j]} (expected a finite number)"
    return None
