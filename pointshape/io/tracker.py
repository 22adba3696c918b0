"""Tracker input: one entry point over the formats, and the device configuration.

``read_tracker`` picks the reader from one small suffix table (or ``format=``);
``DeviceConfig`` is the YAML device file (``configs/devices/polhemus_liberty.yaml``):
unit, output list, sample rate, station names, ``tracker2world`` and the sensor offset.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from pointshape import limits
from pointshape.errors import ConfigError, DataFormatError
from pointshape.io.liberty import _layout, read_liberty_ascii, read_liberty_binary
from pointshape.io.recording import TrackerRecording
from pointshape.io.tracker_csv import read_tracker_csv

TrackerFormat = Literal["auto", "liberty-ascii", "liberty-binary", "csv"]

#: Frame rate of the Polhemus Liberty, used by :func:`read_tracker` to time samples when
#: neither ``sample_rate_hz`` nor a device config gives one and the file has no timestamps.
LIBERTY_RATE_HZ = 240.0

#: Suffix -> format (the one table the dispatch uses).
SUFFIXES: dict[str, str] = {
    ".txt": "liberty-ascii",
    ".liberty": "liberty-ascii",
    ".asc": "liberty-ascii",
    ".bin": "liberty-binary",
    ".lyb": "liberty-binary",
    ".csv": "csv",
}


def format_of(path: str | Path) -> str:
    """The tracker format of ``path`` from its suffix (see :data:`SUFFIXES`)."""
    suffix = Path(path).suffix.lower()
    try:
        return SUFFIXES[suffix]
    except KeyError:
        known = ", ".join(f"{s} ({f})" for s, f in SUFFIXES.items())
        raise DataFormatError(
            f"cannot tell the tracker format from the suffix {suffix or '(none)'!r}: expected "
            f"one of {known}, or pass the format explicitly",
            path=path,
        ) from None


def find_tracker_file(folder: str | Path) -> Path:
    """The one tracker file (by suffix) in ``folder``; an error if there are none or several."""
    folder = Path(folder)
    found = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in SUFFIXES and not p.name.startswith(".")
    )
    if len(found) == 1:
        return found[0]
    suffixes = ", ".join(SUFFIXES)
    if not found:
        raise DataFormatError(f"folder holds no tracker file (suffixes {suffixes})", path=folder)
    names = ", ".join(p.name for p in found)
    raise DataFormatError(
        f"folder holds several tracker files ({names}): pass one of them", path=folder
    )


def check_sensor_offset_m(v: list[float] | None) -> list[float] | None:
    """Validate a sensor -> skin offset (metres, a few mm); ``None`` passes.

    The one check of the device file and the ``read_tracker`` step (a pydantic validator:
    raises ``ValueError``).
    """
    if v is None:
        return v
    if len(v) != 3 or not np.all(np.isfinite(v)):
        raise ValueError(f"expected 3 finite numbers (metres), got {v}")
    if np.linalg.norm(v) > 0.1:
        raise ValueError(f"offset of {np.linalg.norm(v):.3f} m is not a few mm: give it in metres")
    return v


class DeviceConfig(BaseModel):
    """A tracker device file.

    Attributes
    ----------
    name : str
        Device name, for messages and the manifest.
    units : {"in", "cm", "m"}
        Length unit the device writes (``in`` is the Liberty default, ``U1`` gives cm).
    output_list : list of int
        The ``O*`` output list (``[2, 4, 1]``: position, Euler angles, CR LF).
    sample_rate_hz : float
        Frames per second (240 for the Liberty; the paper's recordings are 15 Hz).
    stations : dict of int to str
        Station number -> finger (``{1: thumb, 2: index}``); every one must be in a recording.
    tracker2world : list of lists, shape (4, 4)
        Rigid transform from the tracker frame to the world frame (metres).
    sensor_offset_m : list of float, shape (3,), or None
        Vector in the sensor frame from the sensor to the skin contact, metres; ``None``
        means no compensation (the sensor position is the point).
    """

    model_config = ConfigDict(extra="forbid")

    name: str = "Polhemus Liberty"
    units: Literal["in", "cm", "m"] = "in"
    output_list: list[int] = Field(default_factory=lambda: [2, 4, 1], min_length=1)
    sample_rate_hz: float = Field(240.0, gt=0, le=100_000)
    stations: dict[int, str] = Field(default_factory=lambda: {1: "thumb", 2: "index"}, min_length=1)
    tracker2world: list[list[float]] = Field(default_factory=lambda: np.eye(4).tolist())
    sensor_offset_m: list[float] | None = None

    @field_validator("output_list")
    @classmethod
    def _output_list(cls, v: list[int]) -> list[int]:
        _layout(v)  # raises ConfigError (a ValueError) naming the problem
        return v

    @field_validator("stations")
    @classmethod
    def _stations(cls, v: dict[int, str]) -> dict[int, str]:
        for k, name in v.items():
            if not 1 <= k <= 255:
                raise ValueError(f"station {k}: expected a station number 1-255")
            if not str(name).strip():
                raise ValueError(f"station {k}: expected a name (e.g. thumb)")
        return v

    @field_validator("tracker2world")
    @classmethod
    def _transform(cls, v: list[list[float]]) -> list[list[float]]:
        from pointshape.frames import check_transform

        check_transform(v)  # InputError (a ValueError) on a bad matrix
        return v

    @field_validator("sensor_offset_m")
    @classmethod
    def _offset(cls, v: list[float] | None) -> list[float] | None:
        return check_sensor_offset_m(v)

    @property
    def tracker2world_matrix(self) -> np.ndarray:
        """``tracker2world`` as a float64 array, shape (4, 4)."""
        return np.asarray(self.tracker2world, dtype=np.float64)


def load_device_config(path: str | Path) -> DeviceConfig:
    """Load and validate a device YAML file.

    Raises
    ------
    ConfigError
        Missing file, bad YAML, unknown key or bad value: every problem as
        ``file:line: key: message``.
    """
    from pointshape.io.yamlio import load_model

    return load_model(path, DeviceConfig)[0]


def read_tracker(
    path: str | Path,
    format: TrackerFormat = "auto",
    *,
    units: str | None = None,
    device: DeviceConfig | None = None,
    output_list: Sequence[int] | None = None,
    stations: Mapping[int, str] | Iterable[int] | None = None,
    on_error: str = "raise",
    sample_rate_hz: float | None = None,
) -> TrackerRecording:
    """Read a tracker recording in any supported format.

    Parameters
    ----------
    path : path-like
        The recording (``.txt``/``.liberty``/``.asc``, ``.bin``/``.lyb`` or ``.csv``).
    format : {"auto", "liberty-ascii", "liberty-binary", "csv"}
        ``auto`` picks by suffix.
    units : {"in", "cm", "m"}, optional
        Length unit in the file; default ``device.units``. One of the two must be given:
        units are never guessed.
    device : DeviceConfig, optional
        Supplies the defaults of ``units``, ``output_list``, ``stations`` and
        ``sample_rate_hz``.
    output_list, stations, on_error
        See :func:`pointshape.io.liberty.read_liberty_ascii` (CSV uses only ``stations``).
    sample_rate_hz : float, optional
        Default ``device.sample_rate_hz``, else the Liberty's 240 Hz
        (:data:`LIBERTY_RATE_HZ`); used only when the file has no timestamps.

    Returns
    -------
    recording : TrackerRecording
        In metres, tracker frame.
    """
    path = Path(path)
    if format == "auto":
        fmt = format_of(path)
    elif format in ("liberty-ascii", "liberty-binary", "csv"):
        fmt = format
    else:
        raise ConfigError(
            f"format: expected auto, liberty-ascii, liberty-binary or csv, got {format!r}"
        )
    if units is None:
        if device is None:
            raise ConfigError(
                f"{path}: units not given: pass units ('in', 'cm', 'm') or a "
                "device config (units are never guessed)"
            )
        units = device.units
    if stations is None and device is not None:
        stations = device.stations
    if fmt != "liberty-binary" and path.is_file():  # refuse before parsing millions of lines
        with open(path, "rb") as fh:
            n_lines = sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 20), b""))
        limits.check("tracker_records", n_lines, "the recording", path=path)
    rec = _read_format(path, fmt, units, device, output_list, stations, on_error, sample_rate_hz)
    limits.check("tracker_records", len(rec), "the recording", path=path)
    return rec


def _read_format(path, fmt, units, device, output_list, stations, on_error, sample_rate_hz):
    if fmt == "csv":
        return read_tracker_csv(path, units, stations=stations, on_error=on_error)
    if output_list is None:
        output_list = device.output_list if device is not None else (2, 4, 1)
    if sample_rate_hz is None:
        sample_rate_hz = device.sample_rate_hz if device is not None else LIBERTY_RATE_HZ
    reader = read_liberty_ascii if fmt == "liberty-ascii" else read_liberty_binary
    return reader(
        path,
        units,
        output_list=output_list,
        stations=stations,
        on_error=on_error,
        sample_rate_hz=sample_rate_hz,
    )
