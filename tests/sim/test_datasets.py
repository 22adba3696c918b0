"""Shipped simulated datasets: present, readable, consistent with their truth and the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointshape.frames import matrix_from_euler_zyx
from pointshape.io.liberty import read_liberty_ascii
from pointshape.sim import load_object, simulate_exploration

ROOT = Path(__file__).resolve().parents[2]
DATASETS = ROOT / "datasets"
OBJECTS = ROOT / "configs" / "objects"
SHIPPED = {"wine_bottle": DATASETS / "wine_bottle"} | {
    n: DATASETS / "objects" / n
    for n in ("can", "tilted_can", "ball", "box", "mug", "board", "ball_on_post")
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_dataset_files_and_truth(name):
    folder = SHIPPED[name]
    for f in ("recording.txt", "truth.json", "README.md"):
        assert (folder / f).is_file(), f"{folder / f} missing"
    truth = json.loads((folder / "truth.json").read_text())
    assert truth["object"] == name and truth["units"] == "m" and truth["frame"] == "world"
    assert truth["sample_rate_hz"] == 15 and truth["duration_s"] == 60
    assert truth["sensor_offset_m"] == [0.0, 0.0, 0.006]
    assert truth["recording"]["units"] == "cm" and truth["recording"]["file"] == "recording.txt"
    assert np.asarray(truth["tracker2world"]).shape == (4, 4)
    for p in truth["primitives"]:
        assert {"type", "name", "center", "retrievable", "n_samples"} <= set(p)
        if p["type"] == "cylinder":
            assert np.linalg.norm(p["axis"]) == pytest.approx(1.0)
    readme = (folder / "README.md").read_text()
    assert f"pointshape simulate configs/objects/{name}.yaml" in readme
    assert "BSD-3-Clause" in readme


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_recording_reads_and_lies_on_the_object(name):
    folder = SHIPPED[name]
    truth = json.loads((folder / "truth.json").read_text())
    rec = read_liberty_ascii(
        folder / "recording.txt", units="cm", stations={1: "thumb", 2: "index"}, sample_rate_hz=15
    )
    assert len(rec) == 1800 and rec.stations == [1, 2]
    R = matrix_from_euler_zyx(rec.euler_deg, degrees=True)
    contacts = rec.position + truth["sensor_offset_m"][2] * R[:, :, 2]
    obj = load_object(OBJECTS / f"{name}.yaml")
    d = obj.sdf(contacts)
    outlier = np.zeros(len(rec), dtype=bool)
    for iv in truth["outlier_intervals_s"]:
        outlier |= (
            (rec.station == iv["station"])
            & (rec.frame >= iv["start_frame"])
            & (rec.frame <= iv["end_frame"])
        )
    assert outlier.sum() == truth["n_outlier_samples"]
    assert np.percentile(np.abs(d[~outlier]), 95) < 0.0015  # within the noise (0.46 mm/axis)
    assert np.median(d[outlier]) > 0.01


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_dataset_matches_the_simulator(name, tmp_path):
    """Regenerating with the README's command gives the shipped numbers.

    Compared as numbers (to the file's last digit), not bytes, so that a last-ulp
    difference of another platform's maths library cannot fail it.
    """
    folder = SHIPPED[name]
    sim = simulate_exploration(
        load_object(OBJECTS / f"{name}.yaml"),
        duration_s=60,
        rate_hz=15,
        sensor_offset_m=0.006,
        seed=0,
    )
    from pointshape.sim.writer import write_simulation

    write_simulation(tmp_path, sim, units="cm")
    new = np.array(
        [ln.split() for ln in (tmp_path / "recording.txt").read_text().splitlines()], dtype=float
    )
    old = np.array(
        [ln.split() for ln in (folder / "recording.txt").read_text().splitlines()], dtype=float
    )
    assert new.shape == old.shape
    np.testing.assert_allclose(
        new,
        old,
        atol=1.1e-3,
        rtol=0,  # one last digit
        err_msg=f"datasets for {name} are stale: regenerate them with the command in their README",
    )
    t_new = json.loads((tmp_path / "truth.json").read_text())
    t_old = json.loads((folder / "truth.json").read_text())
    assert t_new["outlier_intervals_s"] == t_old["outlier_intervals_s"]
    assert t_new["phases"] == t_old["phases"]
    assert [p["n_samples"] for p in t_new["primitives"]] == [
        p["n_samples"] for p in t_old["primitives"]
    ]
