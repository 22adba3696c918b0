"""Grasp exploration: shapes, reproducibility, surfaces, sensor, noise, outliers, coverage."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pointshape.errors import ConfigError
from pointshape.frames import matrix_from_euler_zyx
from pointshape.sim import (
    INDEX,
    OUTLIER_THRESHOLD_M,
    PHASE_NAMES,
    THUMB,
    TrackerNoise,
    contact_shares,
    load_object,
    object_from_mapping,
    simulate_exploration,
)
from pointshape.sim.exploration import CONTACT

ALL_OBJECTS = sorted(
    p.stem for p in (Path(__file__).resolve().parents[2] / "configs" / "objects").glob("*.yaml")
)


def test_shapes_and_stations(bottle_sim):
    sim = bottle_sim
    rec = sim.recording
    assert len(rec) == 1800
    assert rec.stations == [THUMB, INDEX] == [1, 2]
    np.testing.assert_array_equal(rec.station[:4], [1, 2, 1, 2])
    np.testing.assert_array_equal(rec.frame, np.repeat(np.arange(900), 2))
    np.testing.assert_allclose(rec.time, rec.frame / 15.0)
    assert rec.position.shape == rec.euler_deg.shape == (1800, 3)
    for arr in (sim.skin, sim.sensor, sim.position_error):
        assert arr.shape == (1800, 3)
    assert sim.sensor2world.shape == (1800, 3, 3)
    for arr in (sim.phase, sim.primitive, sim.outlier, sim.speed, sim.position_std):
        assert arr.shape == (1800,)
    assert np.isfinite(rec.position).all() and np.isfinite(rec.euler_deg).all()


def test_other_duration_and_rate(bottle):
    sim = simulate_exploration(bottle, duration_s=20, rate_hz=30, seed=1)
    assert len(sim.recording) == 2 * 600
    assert sim.truth["n_frames"] == 600 and sim.truth["sample_rate_hz"] == 30


def test_same_seed_same_result_other_seed_differs(bottle):
    a = simulate_exploration(bottle, seed=5)
    b = simulate_exploration(bottle, seed=5)
    c = simulate_exploration(bottle, seed=6)
    np.testing.assert_array_equal(a.recording.position, b.recording.position)
    np.testing.assert_array_equal(a.recording.euler_deg, b.recording.euler_deg)
    assert a.truth == b.truth
    assert not np.allclose(a.recording.position, c.recording.position)


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_noise_free_contacts_lie_on_their_primitive(sims, name, tol):
    sim = sims[name]
    on = sim.phase == CONTACT
    assert on.sum() > 0.8 * len(on)
    assert (sim.primitive[on] >= 0).all() and (sim.primitive[~on] == -1).all()
    d = sim.obj.distances(sim.skin[on])
    own = d[np.arange(on.sum()), sim.primitive[on]]
    np.testing.assert_allclose(own, 0.0, atol=tol.on_surface_m)
    # ... and never inside another part of the object (the union's distance is 0 too).
    np.testing.assert_allclose(sim.obj.sdf(sim.skin[on]), 0.0, atol=tol.on_surface_m)


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_no_sample_passes_through_the_object(sims, name, tol):
    sim = sims[name]
    assert sim.obj.sdf(sim.skin).min() > -tol.on_surface_m


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_sensor_sits_on_the_nail_along_the_inward_normal(sims, name):
    sim = sims[name]
    d = sim.truth["sensor_offset_m"][2]
    assert d == pytest.approx(0.006)
    # contact = p_sensor + R @ [0, 0, d]  (the convention of sources/tactile.py)
    np.testing.assert_allclose(sim.sensor + d * sim.sensor2world[:, :, 2], sim.skin, atol=1e-12)
    R = sim.sensor2world
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_sensor_z_points_into_the_surface(sims):
    sim = sims["ball"]
    ball = sim.obj.primitives[0]
    on = sim.phase == CONTACT
    inward = -(sim.skin[on] - ball.center) / ball.radius
    np.testing.assert_allclose(sim.sensor2world[on][:, :, 2], inward, atol=1e-9)
    np.testing.assert_allclose(sim.obj.sdf(sim.sensor[on]), 0.006, atol=1e-9)


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_recorded_contacts_are_within_the_noise_of_the_surface(sims, name, tol):
    sim = sims[name]
    on = sim.phase == CONTACT
    contacts = sim.contacts_from_recording()[on]
    z = sim.obj.sdf(contacts) / sim.position_std[on]
    # The normal component of isotropic noise has the per-axis std.
    assert tol.rms_ratio[0] < math.sqrt(np.mean(z**2)) < tol.rms_ratio[1]
    assert np.abs(z).max() < 5.0
    # Without the offset compensation the points sit ~6 mm outside.
    raw = sim.recording.position[on]
    assert np.median(sim.obj.sdf(raw)) == pytest.approx(0.006, abs=0.001)


def test_recorded_orientation_is_the_noisy_sensor_orientation(bottle_sim, tol):
    sim = bottle_sim
    R = matrix_from_euler_zyx(sim.recording.euler_deg, degrees=True)
    cos = (np.einsum("nij,nij->n", R, sim.sensor2world) - 1.0) / 2.0
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    # Rotation-vector noise 0.2 deg per axis: angle RMS = 0.2 * sqrt(3).
    assert math.sqrt(np.mean(angle**2)) == pytest.approx(0.2 * math.sqrt(3), rel=tol.std_rel)


def test_position_noise_matches_the_model(bottle_sim, tol):
    sim = bottle_sim
    err = sim.recording.position - sim.sensor  # tracker2world is the identity
    np.testing.assert_allclose(err, sim.position_error, atol=1e-12)
    np.testing.assert_allclose(sim.position_std, sim.noise.std(sim.speed))
    z = err / sim.position_std[:, None]
    np.testing.assert_allclose(z.std(axis=0), 1.0, rtol=tol.std_rel)
    assert np.abs(z.mean(axis=0)).max() < 0.1


def _fit_floor_and_slope(sim):
    """Least squares of |err|^2 = e0^2 + k^2 v^2 over the samples (3-D)."""
    err = sim.recording.position - sim.sensor
    A = np.column_stack([np.ones_like(sim.speed), sim.speed**2])
    (a, b), *_ = np.linalg.lstsq(A, (err**2).sum(axis=1), rcond=None)
    return math.sqrt(max(a, 0.0)), math.sqrt(max(b, 0.0))


def test_static_floor_is_recovered(bottle, tol):
    noise = TrackerNoise(floor_rms_m=8e-4, rms_per_speed_s=0.0)
    sim = simulate_exploration(bottle, seed=11, noise=noise)
    floor, _ = _fit_floor_and_slope(sim)
    assert floor == pytest.approx(8e-4, rel=tol.std_rel)
    err = sim.recording.position - sim.sensor
    assert math.sqrt((err**2).sum(axis=1).mean()) == pytest.approx(8e-4, rel=tol.std_rel)


def test_speed_dependent_part_is_recovered(bottle, tol):
    # Without the floor the error is all speed: 3-D RMS = 2.21e-3 s * speed.
    noise = TrackerNoise(floor_rms_m=0.0, rms_per_speed_s=2.21e-3)
    sim = simulate_exploration(bottle, seed=12, noise=noise)
    err = np.linalg.norm(sim.recording.position - sim.sensor, axis=1)
    moving = sim.speed > 0.01
    ratio = math.sqrt(np.mean(err[moving] ** 2 / (2.21e-3 * sim.speed[moving]) ** 2))
    assert ratio == pytest.approx(1.0, rel=tol.std_rel)
    _, slope = _fit_floor_and_slope(sim)
    assert slope == pytest.approx(2.21e-3, rel=0.15)
    # Faster samples are noisier: the top speed quartile has more error than the bottom one.
    q1, q3 = np.quantile(sim.speed[moving], [0.25, 0.75])
    assert err[moving & (sim.speed > q3)].mean() > 1.5 * err[moving & (sim.speed < q1)].mean()


def test_default_model_both_parts(bottle_sim):
    floor, slope = _fit_floor_and_slope(bottle_sim)
    assert floor == pytest.approx(8e-4, rel=0.1)
    assert 0.0 <= slope < 6e-3  # the slope is weak next to the floor at hand speeds


def _mask_from_truth(sim):
    truth = sim.truth
    mask = np.zeros(len(sim.recording), dtype=bool)
    for iv in truth["outlier_intervals_s"]:
        t = sim.recording.time
        m = (
            (sim.recording.station == iv["station"])
            & (t >= iv["start_s"] - 1e-9)
            & (t <= iv["end_s"] + 1e-9)
        )
        mask |= m
    return mask


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_outliers_are_where_the_truth_says(sims, name):
    sim = sims[name]
    truth = sim.truth
    mask = _mask_from_truth(sim)
    np.testing.assert_array_equal(mask, sim.outlier)
    assert truth["n_outlier_samples"] == int(mask.sum())
    assert 0.03 < mask.mean() < 0.2
    d = sim.obj.sdf(sim.skin)
    assert (d[mask] > OUTLIER_THRESHOLD_M).all()
    assert (d[~mask] <= OUTLIER_THRESHOLD_M).all()
    kinds = {iv["kind"] for iv in truth["outlier_intervals_s"]}
    assert {"approach", "retreat", "liftoff"} <= kinds <= set(PHASE_NAMES)
    # The recording starts and ends off the object, with both fingers.
    assert mask[:2].all() and mask[-2:].all()
    # Three lift-offs, one finger each, each leaving the surface.
    lifts = [p for p in truth["phases"] if p["kind"] == "liftoff"]
    assert len(lifts) == 3
    for p in lifts:
        (st,) = p["stations"]
        sel = (
            (sim.recording.station == st)
            & (sim.recording.frame >= p["start_frame"])
            & (sim.recording.frame <= p["end_frame"])
        )
        assert mask[sel].sum() >= sel.sum() - 2
        assert d[sel].max() > 0.012


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_hand_rests_20_to_30_cm_away(sims, name):
    sim = sims[name]
    for rows in (slice(0, 2), slice(-2, None)):
        dist = np.linalg.norm(sim.skin[rows] - sim.obj.center, axis=1)
        assert ((dist > 0.20) & (dist < 0.30)).all()


def test_contact_shares(bottle):
    shares = contact_shares(bottle)
    assert shares.sum() == pytest.approx(1.0)
    body, shoulder, neck = bottle.primitives
    assert shares[2] == pytest.approx(0.2)  # the neck is raised to the minimum share
    assert shares[0] / shares[1] == pytest.approx(body.area() / shoulder.area())


def test_explicit_shares_are_kept():
    obj = object_from_mapping(
        {
            "name": "two",
            "primitives": [
                {
                    "type": "sphere",
                    "name": "a",
                    "center": [0.4, 0, 0.1],
                    "radius": 0.05,
                    "share": 0.7,
                },
                {"type": "sphere", "name": "b", "center": [0.4, 0, 0.3], "radius": 0.05},
            ],
        }
    )
    np.testing.assert_allclose(contact_shares(obj), [0.7, 0.3])
    sim = simulate_exploration(obj, seed=0)
    n = [p["n_samples"] for p in sim.truth["primitives"]]
    assert n[0] / (n[0] + n[1]) == pytest.approx(0.7, abs=0.03)


def test_bottle_coverage(bottle_sim):
    sim, obj = bottle_sim, bottle_sim.obj
    on = sim.phase == CONTACT
    counts = np.bincount(sim.primitive[on], minlength=3)
    assert counts[obj.index("neck")] >= 0.18 * on.sum()
    assert counts[obj.index("shoulder")] > 50
    for i in range(3):  # both fingers on every part
        for st in (THUMB, INDEX):
            assert ((sim.primitive == i) & (sim.recording.station == st)).sum() > 20
    for name in ("body", "neck"):
        prim = obj.primitives[obj.index(name)]
        pts = sim.skin[on & (sim.primitive == obj.index(name))]
        rel = pts - prim.center
        theta = np.arctan2(rel[:, 1], rel[:, 0])
        hist, _ = np.histogram(theta, bins=12, range=(-math.pi, math.pi))
        assert hist.min() >= 0.02 * len(pts), f"{name}: angles {hist}"
        s = rel @ prim.axis
        lo, hi = prim.s_limits()
        assert s.min() < lo + 0.1 * (hi - lo) and s.max() > hi - 0.1 * (hi - lo)


def test_board_faces_and_rim_are_explored(sims):
    sim = sims["board"]
    board = sim.obj.primitives[0]
    on = sim.phase == CONTACT
    h = (sim.skin[on] - board.center) @ board.normal
    t2 = board.thickness / 2
    top = np.isclose(h, t2, atol=1e-9).mean()
    bottom = np.isclose(h, -t2, atol=1e-9).mean()
    rim = (np.abs(h) < t2 - 1e-9).mean()
    assert top > 0.25 and bottom > 0.25 and rim > 0.1


def test_box_all_six_faces(sims):
    sim = sims["box"]
    box = sim.obj.primitives[0]
    local = (sim.skin[sim.phase == CONTACT] - box.center) @ box.rotation
    on_face = np.isclose(np.abs(local), box.size / 2, atol=1e-9)
    for k in range(3):
        for sign in (-1, 1):
            assert (on_face[:, k] & (np.sign(local[:, k]) == sign)).sum() > 30


def test_ball_on_post_both_parts(sims):
    truth = sims["ball_on_post"].truth
    n = {p["name"]: p["n_samples"] for p in truth["primitives"]}
    total = sum(n.values())
    assert n["ball"] > 0.4 * total and n["post"] > 0.2 * total
    assert {p["type"] for p in truth["primitives"]} == {"sphere", "cylinder"}


def test_mug_handle_is_touched_but_not_retrievable(sims):
    truth = sims["mug"].truth
    handle = next(p for p in truth["primitives"] if p["name"] == "handle")
    assert handle["type"] == "torus" and handle["retrievable"] is False
    assert handle["n_samples"] > 100


def test_tracker2world(tmp_path):
    T = np.array(
        [[0.0, -1.0, 0.0, 0.5], [1.0, 0.0, 0.0, -0.1], [0.0, 0.0, 1.0, 0.2], [0.0, 0.0, 0.0, 1.0]]
    )
    obj = object_from_mapping(
        {
            "name": "ball",
            "tracker2world": T.tolist(),
            "primitives": [
                {"type": "sphere", "name": "ball", "center": [0.4, 0, 0.1], "radius": 0.05}
            ],
        }
    )
    sim = simulate_exploration(obj, seed=0, noise=TrackerNoise(0.0, 0.0, 0.0))
    world = sim.recording.position @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(world, sim.sensor, atol=1e-12)
    R = T[:3, :3] @ matrix_from_euler_zyx(sim.recording.euler_deg, degrees=True)
    np.testing.assert_allclose(R, sim.sensor2world, atol=1e-9)
    np.testing.assert_allclose(sim.truth["tracker2world"], T)
    np.testing.assert_allclose(sim.contacts_from_recording(), sim.skin, atol=1e-12)


def test_zero_sensor_offset(bottle):
    sim = simulate_exploration(bottle, seed=0, sensor_offset_m=0.0)
    np.testing.assert_allclose(sim.sensor, sim.skin)
    assert sim.truth["sensor_offset_m"] == [0.0, 0.0, 0.0]


def test_duration_too_short(bottle):
    with pytest.raises(ConfigError, match="use a duration of at least 8 s"):
        simulate_exploration(bottle, duration_s=4.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"sensor_offset_m": -0.001}, "sensor_offset_m"),
        ({"sensor_offset_m": 0.2}, "sensor_offset_m"),
        ({"seed": -1}, "seed"),
        ({"duration_s": math.nan}, "duration_s"),
    ],
)
def test_bad_arguments(bottle, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        simulate_exploration(bottle, **kwargs)


def test_loads_and_runs_every_object(objects_dir):
    for name in ALL_OBJECTS:
        sim = simulate_exploration(load_object(objects_dir / f"{name}.yaml"), seed=0)
        assert len(sim.skin) == len(sim.phase) > 0, name
