"""Synthetic exploration traces with known outliers (no dependency on pointshape.sim)."""

from __future__ import annotations

import numpy as np
import pytest

RADIUS = 0.04  # m
HEIGHT = 0.15  # m
OFF_SURFACE = 0.005  # m: a point farther than this from the cylinder is an outlier


def cylinder_distance(points: np.ndarray) -> np.ndarray:
    """Distance of points to the lateral surface of the cylinder (axis z, from z=0 to HEIGHT)."""
    dr = np.hypot(points[:, 0], points[:, 1]) - RADIUS
    dz = np.maximum(np.maximum(-points[:, 2], points[:, 2] - HEIGHT), 0.0)
    return np.hypot(dr, dz)


def cylinder_trace(seed: int = 0, n_surface: int = 1500, noise: float = 0.0005, taps: int = 0):
    """A fingertip tracing a cylinder, with the kinds of outliers a real trace has.

    The finger zigzags round the lateral surface (``n_surface`` samples, tracker
    noise ``noise``), arriving along a straight approach path and leaving along a
    retreat path (40 samples each, sparse: the hand moves fast there), lifting off
    three times to reposition (the samples of a stretch of the surface are
    replaced by 8 samples on an arc 15-30 mm off the surface), plus 12 tracker
    glitches uniform in a box round the object. ``taps`` adds out-and-back hops
    of 10 samples straight off the surface (the finger tapping).

    Returns
    -------
    points : ndarray, shape (n, 3)
        In time order.
    is_outlier : ndarray of bool, shape (n,)
        True for points farther than ``OFF_SURFACE`` from the cylinder.
    kind : ndarray of str, shape (n,)
        "surface", "approach", "retreat", "liftoff", "glitch" or "tap".
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_surface)
    theta = 2 * np.pi * 6 * t + 0.3 * np.sin(2 * np.pi * 40 * t)
    z = HEIGHT * (0.5 + 0.45 * np.sin(2 * np.pi * 9 * t))
    surface = np.c_[RADIUS * np.cos(theta), RADIUS * np.sin(theta), z]
    surface += rng.normal(0.0, noise, surface.shape)

    def line(a, b, k):
        s = np.linspace(0.0, 1.0, k)[:, None]
        return a + s * (b - a) + rng.normal(0.0, noise, (k, 3))

    pieces: list[tuple[np.ndarray, str]] = []
    pieces.append((line(np.array([0.30, 0.15, 0.35]), surface[0], 40), "approach"))
    cuts = np.sort(rng.choice(np.arange(150, n_surface - 150, 60), 3, replace=False))
    start = 0
    for cut in cuts:
        pieces.append((surface[start:cut], "surface"))
        gap = 60
        s = np.linspace(0.0, 1.0, 8)
        th = theta[cut] + s * (theta[cut + gap] - theta[cut])
        zz = z[cut] + s * (z[cut + gap] - z[cut])
        rr = RADIUS + np.sin(np.pi * s) * rng.uniform(0.015, 0.03)
        arc = np.c_[rr * np.cos(th), rr * np.sin(th), zz] + rng.normal(0.0, noise, (8, 3))
        pieces.append((arc, "liftoff"))
        start = cut + gap
    pieces.append((surface[start:], "surface"))
    pieces.append((line(surface[-1], np.array([-0.25, 0.30, 0.40]), 40), "retreat"))
    pieces.append((rng.uniform([-0.3, -0.3, -0.1], [0.3, 0.3, 0.4], (12, 3)), "glitch"))
    for i in rng.choice(np.arange(100, n_surface - 100), taps, replace=False):
        base = surface[i]
        out = np.r_[base[:2] / np.hypot(*base[:2]), 0.0]
        lift = np.sin(np.linspace(0, np.pi, 10))[:, None] * rng.uniform(0.015, 0.03)
        pieces.append((base + lift * out + rng.normal(0.0, noise, (10, 3)), "tap"))
    points = np.vstack([p for p, _ in pieces])
    kind = np.concatenate([np.full(len(p), k) for p, k in pieces])
    return points, cylinder_distance(points) > OFF_SURFACE, kind


@pytest.fixture
def trace():
    return cylinder_trace(0)


@pytest.fixture(scope="session")
def make_trace():
    """The trace generator itself, for tests that need several seeds."""
    return cylinder_trace
