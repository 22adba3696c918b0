"""foreground_mask: the scene in front of the first empty depth gap."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.segmentation.depth import foreground_mask


def _scene(seed=0, far=True):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(3000, 3))
    dirs = d / np.linalg.norm(d, axis=1, keepdims=True)
    dirs[:, 2] = np.abs(dirs[:, 2]) + 1.0
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    near = dirs[:2000] * rng.uniform(0.7, 1.1, (2000, 1))
    back = dirs[2000:] * rng.uniform(2.0, 2.4, (1000, 1)) if far else np.empty((0, 3))
    return np.vstack([near, back]), len(near)


def test_background_behind_a_gap_is_cut():
    x, n_near = _scene()
    m = foreground_mask(x)
    assert m.shape == (len(x),) and m.dtype == bool
    assert m[:n_near].all() and not m[n_near:].any()


def test_no_gap_keeps_everything_and_sensor_origin_matters():
    x, _ = _scene(far=False)
    assert foreground_mask(x).all()
    # a continuous ramp of depths (a table receding) has no gap
    ramp = np.c_[np.zeros((500, 2)), np.linspace(0.5, 2.5, 500)]
    assert foreground_mask(ramp).all()
    # seen from far away, both parts are at nearly the same distance: no gap
    y, _ = _scene()
    assert foreground_mask(y, origin=(100.0, 0.0, 0.0)).all()


def test_the_gap_must_be_long_and_behind_half_the_points():
    x, n_near = _scene()
    assert foreground_mask(x, gap=1.5).all()  # the gap is ~0.9 m
    # a few stray points in front of the scene do not make it "background"
    stray = np.c_[np.zeros((10, 2)), np.full(10, 0.1)]
    m = foreground_mask(np.vstack([stray, x]))
    assert m[: 10 + n_near].all() and not m[10 + n_near :].any()


@pytest.mark.parametrize("kw", [{"gap": 0.0}, {"gap": np.nan}, {"bin_size": 1.0}])
def test_bad_parameters(kw):
    x, _ = _scene()
    with pytest.raises(InputError, match="gap"):
        foreground_mask(x, **kw)


def test_bad_points():
    with pytest.raises(InputError):
        foreground_mask(np.array([[0.0, np.nan, 1.0]]))
