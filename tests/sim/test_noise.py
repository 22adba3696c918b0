"""Tracker error model: known answers, bad input, sampled statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.sim import TrackerNoise, tracker_error_rms, tracker_error_std


def test_known_answers():
    # Static: the floor. At 10 cm/s: sqrt(0.8^2 + 0.221^2) mm. At 1 m/s: about 2.35 mm.
    rms = tracker_error_rms(np.array([0.0, 0.1, 1.0]))
    np.testing.assert_allclose(
        rms * 1000, [0.8, math.hypot(0.8, 0.221), math.hypot(0.8, 2.21)], rtol=1e-12
    )
    np.testing.assert_allclose(tracker_error_std([0.0, 0.1, 1.0]), rms / math.sqrt(3.0))


def test_speed_part_is_linear():
    v = np.linspace(0.0, 2.0, 21)
    rms = tracker_error_rms(v, floor_rms_m=0.0)
    np.testing.assert_allclose(rms, 2.21e-3 * v, rtol=1e-12)  # 0.0221 cm per 10 cm/s


def test_shapes():
    noise = TrackerNoise()
    rng = np.random.default_rng(0)
    assert noise.sample_positions(np.zeros(7), rng).shape == (7, 3)
    R = noise.sample_rotations(5, rng)
    assert R.shape == (5, 3, 3)
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (5, 3, 3)), atol=1e-12
    )


@pytest.mark.parametrize("bad", [[-0.1], [np.nan], [np.inf]])
def test_bad_speed(bad):
    with pytest.raises(InputError, match="speed"):
        tracker_error_rms(bad)


@pytest.mark.parametrize(
    "kwargs", [{"floor_rms_m": -1e-3}, {"rms_per_speed_s": math.nan}, {"orientation_std_deg": -1.0}]
)
def test_bad_parameters(kwargs):
    with pytest.raises(InputError, match="Expected"):
        TrackerNoise(**kwargs)
    if "floor_rms_m" in kwargs:
        with pytest.raises(InputError):
            tracker_error_rms([0.1], **kwargs)


@pytest.mark.parametrize("speed", [0.0, 0.1, 0.5, 1.0])
def test_sampled_statistics_match_the_model(speed, tol):
    noise = TrackerNoise()
    rng = np.random.default_rng(1)
    n = 40_000
    err = noise.sample_positions(np.full(n, speed), rng)
    assert np.abs(err.mean(axis=0)).max() < 5 * noise.std([speed])[0] / math.sqrt(n)
    np.testing.assert_allclose(err.std(axis=0), noise.std([speed])[0], rtol=tol.std_rel / 3)
    rms3 = math.sqrt((err**2).sum(axis=1).mean())
    assert rms3 == pytest.approx(noise.rms([speed])[0], rel=tol.std_rel / 3)


def test_rotation_noise_statistics(tol):
    noise = TrackerNoise(orientation_std_deg=0.3)
    R = noise.sample_rotations(20_000, np.random.default_rng(2))
    from scipy.spatial.transform import Rotation

    rv = np.degrees(Rotation.from_matrix(R).as_rotvec())
    np.testing.assert_allclose(rv.std(axis=0), 0.3, rtol=tol.std_rel / 3)


def test_zero_noise_is_exact():
    noise = TrackerNoise(0.0, 0.0, 0.0)
    rng = np.random.default_rng(0)
    assert not noise.sample_positions(np.ones(10), rng).any()
    eye = np.broadcast_to(np.eye(3), (3, 3, 3))
    np.testing.assert_allclose(noise.sample_rotations(3, rng), eye)
