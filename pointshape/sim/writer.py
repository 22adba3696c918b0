"""Write a simulation as a dataset folder: ``recording.txt`` (Liberty ASCII) and ``truth.json``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pointshape.errors import ConfigError
from pointshape.io.outdir import atomic_write_json
from pointshape.sim.exploration import Simulation

RECORDING_NAME = "recording.txt"
TRUTH_NAME = "truth.json"


def truth_with_recording(sim: Simulation, units: str) -> dict[str, Any]:
    """``sim.truth`` plus how the recording file is written (name, format, unit)."""
    truth = dict(sim.truth)
    truth["recording"] = {
        "file": RECORDING_NAME,
        "format": "liberty_ascii",
        "output_list": [2, 4, 1],
        "units": units,
        "frame": "tracker",
        "sample_rate_hz": truth["sample_rate_hz"],
    }
    return truth


def write_simulation(folder: str | Path, sim: Simulation, units: str = "cm") -> list[Path]:
    """Write ``recording.txt`` and ``truth.json`` into ``folder`` (created if needed).

    Each file is written atomically; for an all-or-nothing folder wrap this in
    :func:`pointshape.io.outdir.staged_output_dir` (as ``pointshape simulate`` does).

    Parameters
    ----------
    folder : path-like
    sim : Simulation
    units : {"in", "cm", "m"}
        Length unit of the Liberty ASCII positions (``cm`` = the device's ``U1``).

    Returns
    -------
    paths : list of Path
        The two files written.
    """
    from pointshape.io.liberty import write_liberty_ascii

    if units not in ("in", "cm", "m"):
        raise ConfigError(f"units: expected 'in', 'cm' or 'm', got {units!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rec = write_liberty_ascii(folder / RECORDING_NAME, sim.recording, units=units)
    truth = atomic_write_json(folder / TRUTH_NAME, truth_with_recording(sim, units))
    return [rec, truth]
