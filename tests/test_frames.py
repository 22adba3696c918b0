import numpy as np
import pytest

from pointshape.errors import ConfigError, InputError
from pointshape.frames import (
    FrameGraph,
    check_transform,
    euler_zyx_from_matrix,
    invert_transform,
    matrix_from_euler_zyx,
    split_transform_name,
    transform_from,
    transform_points,
)


def _random_transform(rng):
    R = matrix_from_euler_zyx(rng.uniform(-np.pi, np.pi, 3))
    return transform_from(R, rng.normal(size=3))


def test_euler_roundtrip_and_polhemus_convention():
    # azimuth 90 deg about z maps the sensor x axis onto tracker y.
    R = matrix_from_euler_zyx([90.0, 0.0, 0.0], degrees=True)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # elevation about the new y, roll about the newest x: R = Rz Ry Rx.
    a, e, r = np.deg2rad([30.0, 20.0, 10.0])
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(e), 0, np.sin(e)], [0, 1, 0], [-np.sin(e), 0, np.cos(e)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    np.testing.assert_allclose(matrix_from_euler_zyx([a, e, r]), Rz @ Ry @ Rx, atol=1e-12)
    np.testing.assert_allclose(euler_zyx_from_matrix(Rz @ Ry @ Rx), [a, e, r], atol=1e-12)


def test_invert_and_transform_points():
    rng = np.random.default_rng(0)
    A2B = _random_transform(rng)
    pts = rng.normal(size=(10, 3))
    back = transform_points(invert_transform(A2B), transform_points(A2B, pts))
    np.testing.assert_allclose(back, pts, atol=1e-12)


def test_check_transform_rejects_bad_input():
    with pytest.raises(InputError, match=r"shape \(4, 4\)"):
        check_transform(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = -1  # reflection
    with pytest.raises(InputError, match="proper rotation"):
        check_transform(bad)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        check_transform(nan)


def test_frame_graph_chains_and_inverts():
    rng = np.random.default_rng(1)
    tracker2world = _random_transform(rng)
    camera_left2world = _random_transform(rng)
    g = FrameGraph({"tracker2world": tracker2world, "camera_left2world": camera_left2world})
    tracker2camera = g.get("tracker", "camera_left")
    np.testing.assert_allclose(
        tracker2camera, invert_transform(camera_left2world) @ tracker2world, atol=1e-12
    )
    np.testing.assert_allclose(g.get("world", "world"), np.eye(4))
    with pytest.raises(ConfigError, match="no transform from frame 'tracker' to 'camera_right'"):
        g.get("tracker", "camera_right")
    with pytest.raises(ConfigError, match="not of the form"):
        FrameGraph({"trackerworld": np.eye(4)})


@pytest.mark.parametrize(
    ("name", "frames"),
    [
        ("tracker2world", ("tracker", "world")),
        ("station22world", ("station2", "world")),
        ("station12camera_left", ("station1", "camera_left")),
        ("camera_left2camera_right", ("camera_left", "camera_right")),
    ],
)
def test_transform_names_split_at_the_2_before_a_frame_name(name, frames):
    assert split_transform_name(name) == frames
    g = FrameGraph({name: np.eye(4)})
    assert g.frames == sorted(frames)


@pytest.mark.parametrize(
    ("name", "match"),
    [("trackerworld", "not of the form"), ("2world", "not of the form"), ("a2b2c", "can be read")],
)
def test_bad_transform_names(name, match):
    with pytest.raises(ConfigError, match=match):
        split_transform_name(name)
