"""Tactile source: contact points from sensor poses, recording -> world cloud."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.cloud import attributes_of, n_points, points_of
from pointshape.errors import InputError
from pointshape.frames import matrix_from_euler_zyx
from pointshape.io.recording import TrackerRecording
from pointshape.sources import contact_points, recording_to_cloud

TOL = 1e-12


def recording(n=6):
    rng = np.random.default_rng(2)
    return TrackerRecording(
        station=np.tile([1, 2], n // 2),
        position=rng.normal(0, 0.1, (n, 3)),
        euler_deg=rng.uniform(-170, 170, (n, 3)),
        time=np.repeat(np.arange(n // 2) / 15.0, 2),
        frame=np.repeat(np.arange(n // 2), 2),
    )


def test_contact_identity_orientation_adds_offset():
    c = contact_points([[1.0, 2.0, 3.0]], [[0.0, 0.0, 0.0]], [0.0, 0.0, 0.005])
    np.testing.assert_allclose(c, [[1.0, 2.0, 3.005]], atol=TOL)


@pytest.mark.parametrize(
    ("euler", "expected"),
    [
        ([90.0, 0.0, 0.0], [0.0, 0.01, 0.0]),  # azimuth 90: sensor x -> tracker y
        ([0.0, 90.0, 0.0], [0.0, 0.0, -0.01]),  # elevation 90: sensor x -> tracker -z
        ([0.0, 0.0, 90.0], [0.01, 0.0, 0.0]),  # roll about x leaves an x offset alone
    ],
)
def test_contact_known_rotations(euler, expected):
    c = contact_points([[0.0, 0.0, 0.0]], [euler], [0.01, 0.0, 0.0])
    np.testing.assert_allclose(c[0], expected, atol=TOL)


def test_contact_z_offset_follows_the_pad():
    """Sensor +z points through the pad into the surface; elevation -90 deg turns the
    sensor's +z to the tracker's -x, so the contact lies 8 mm along -x of the sensor."""
    c = contact_points([[0.0, 0.0, 0.1]], [[0.0, -90.0, 0.0]], [0.0, 0.0, 0.008])
    np.testing.assert_allclose(c[0], [-0.008, 0.0, 0.1], atol=TOL)


def test_contact_matches_rotation_matrices():
    rec = recording(8)
    d = np.array([0.001, -0.002, 0.008])
    c = contact_points(rec.position, rec.euler_deg, d)
    R = matrix_from_euler_zyx(rec.euler_deg, degrees=True)
    expect = np.array([p + Ri @ d for p, Ri in zip(rec.position, R, strict=True)])
    np.testing.assert_allclose(c, expect, atol=TOL)
    assert c.shape == (8, 3)
    # the offset length is kept
    np.testing.assert_allclose(np.linalg.norm(c - rec.position, axis=1), np.linalg.norm(d))


def test_contact_bad_input():
    with pytest.raises(InputError, match=r"shape \(n_points, 3\)"):
        contact_points([[0, 0]], [[0, 0, 0]], [0, 0, 1])
    with pytest.raises(InputError, match="euler_deg of shape"):
        contact_points([[0, 0, 0]], [[0, 0, 0], [0, 0, 0]], [0, 0, 1])
    with pytest.raises(InputError, match="sensor_offset_m of shape"):
        contact_points([[0, 0, 0]], [[0, 0, 0]], [0, 1])
    with pytest.raises(InputError, match="NaN"):
        contact_points([[0, 0, 0]], [[0, np.nan, 0]], [0, 0, 1])
    with pytest.raises(InputError, match="NaN"):
        contact_points([[0, 0, 0]], [[0, 0, 0]], [0, np.inf, 1])


def test_contact_empty():
    assert contact_points(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 1]).shape == (0, 3)


def test_recording_to_cloud_attributes():
    rec = recording()
    pcd = recording_to_cloud(rec)
    assert n_points(pcd) == 6
    np.testing.assert_allclose(points_of(pcd), rec.position, atol=TOL)
    a = attributes_of(pcd)
    assert set(a) == {"station", "time", "frame", "orientation"}
    assert a["station"].dtype == np.int32 and a["station"].shape == (6, 1)
    assert a["frame"].dtype == np.int32 and a["time"].dtype == np.float64
    np.testing.assert_array_equal(a["station"][:, 0], rec.station)
    np.testing.assert_allclose(a["time"][:, 0], rec.time)
    np.testing.assert_allclose(a["orientation"], rec.euler_deg)  # tracker frame, degrees


def test_recording_to_cloud_transform_and_offset():
    rec = recording()
    T = np.eye(4)
    T[:3, :3] = matrix_from_euler_zyx([90.0, 0.0, 0.0], degrees=True)
    T[:3, 3] = [0.5, 0.0, -0.2]
    d = [0.0, 0.0, 0.006]
    pcd = recording_to_cloud(rec, T, d)
    contact = contact_points(rec.position, rec.euler_deg, d)
    expect = contact @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(points_of(pcd), expect, atol=TOL)
    # world x of a tracker point = -tracker y + 0.5 (90 deg about z)
    np.testing.assert_allclose(points_of(pcd)[:, 0], -contact[:, 1] + 0.5, atol=TOL)


def test_recording_to_cloud_orientations_are_in_the_world_frame():
    """Orientations are rotated into the world frame with the positions (issue 9)."""
    rec = recording()
    T = np.eye(4)
    T[:3, :3] = matrix_from_euler_zyx([90.0, 20.0, -10.0], degrees=True)
    T[:3, 3] = [0.5, 0.0, -0.2]
    d = np.array([0.0, 0.0, 0.006])
    pcd = recording_to_cloud(rec, T, d)
    world_R = matrix_from_euler_zyx(attributes_of(pcd)["orientation"], degrees=True)
    expect_R = T[:3, :3] @ matrix_from_euler_zyx(rec.euler_deg, degrees=True)
    np.testing.assert_allclose(world_R, expect_R, atol=1e-12)
    # the world-frame orientation carries the offset from the world-frame sensor position
    sensor_world = rec.position @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(sensor_world + world_R @ d, points_of(pcd), atol=TOL)


def test_recording_to_cloud_bad_transform():
    with pytest.raises(InputError, match="shape"):
        recording_to_cloud(recording(), np.eye(3))
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(InputError, match="proper rotation"):
        recording_to_cloud(recording(), T)
