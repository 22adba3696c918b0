"""Bayesian fusion (agreeing, disagreeing, clamping, grids) and surface extraction."""

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.fusion import GridSpec, OccupancyMap, extract_surface, fuse, smooth_log_odds

VOXEL = 0.002
RADIUS_TOL = 0.0015  # sphere radius from marching cubes (m)


def _spec():
    return GridSpec.from_roi([0, 0, 0], [0.02, 0.02, 0.02], VOXEL)


def _one(update: float, key: int = 5):
    m = OccupancyMap(_spec())
    m.integrate([key], [update])
    return m


class TestFuse:
    def test_two_agreeing_sensors_raise_the_probability(self):
        a, b = _one(0.8), _one(0.8)
        f = fuse([a, b])
        p = f.probability.reshape(-1)[5]
        assert p > a.probability.reshape(-1)[5] > 0.5
        assert f.log_odds.reshape(-1)[5] == pytest.approx(1.6)

    def test_a_disagreeing_sensor_lowers_it(self):
        f = fuse([_one(0.8), _one(-0.4)])
        assert 0.5 < f.probability.reshape(-1)[5] < _one(0.8).probability.reshape(-1)[5]
        assert f.log_odds.reshape(-1)[5] == pytest.approx(0.4)

    def test_clamping_holds(self):
        p = _one(0).params
        f = fuse([_one(p.log_max), _one(p.log_max), _one(p.log_max)])
        assert f.log_odds.reshape(-1)[5] == pytest.approx(p.log_max)
        f = fuse([_one(p.log_min), _one(p.log_min)])
        assert f.probability.reshape(-1)[5] == pytest.approx(p.clamp_min)

    def test_unobserved_in_one_map_leaves_the_other(self):
        a, b = _one(0.8, key=5), _one(-0.4, key=9)
        f = fuse([a, b])
        assert f.n_observed == 2
        assert f.log_odds.reshape(-1)[5] == pytest.approx(0.8)
        assert f.log_odds.reshape(-1)[9] == pytest.approx(-0.4)

    def test_maps_on_different_grids(self):
        other = OccupancyMap(GridSpec.from_roi([0, 0, 0], [0.02, 0.02, 0.02], 0.004))
        with pytest.raises(InputError, match="different grids"):
            fuse([_one(1.0), other])
        with pytest.raises(InputError):
            fuse([])


def _sphere_map(radius=0.012, observed_half=False):
    spec = GridSpec.from_roi([-0.02, -0.02, -0.02], [0.02, 0.02, 0.02], VOXEL)
    m = OccupancyMap(spec)
    ijk = np.argwhere(np.ones(spec.shape, bool))
    r = np.linalg.norm(spec.centres(ijk), axis=1)
    L = np.where(r < radius, m.params.log_max, m.params.log_min)
    keep = ijk[:, 0] < spec.shape[0] // 2 if observed_half else np.ones(len(ijk), bool)
    return OccupancyMap.from_sparse(spec, ijk[keep], L[keep])


class TestSurface:
    def test_sphere_radius_and_outward_faces(self):
        V, F = extract_surface(_sphere_map())
        r = np.linalg.norm(V, axis=1)
        assert abs(np.median(r) - 0.012) < RADIUS_TOL
        a, b, c = (V[F[:, i]] for i in range(3))
        volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
        assert volume == pytest.approx(4 / 3 * np.pi * 0.012**3, rel=0.15)

    def test_only_observed_cubes_are_meshed(self):
        V, _ = extract_surface(_sphere_map(observed_half=True), sigma_voxels=0, min_certainty=1)
        assert len(V) and V[:, 0].max() < 0.0

    def test_normalized_convolution_fills_a_one_voxel_gap(self):
        m = _sphere_map()
        hole = np.zeros(m.spec.shape, bool)
        hole[2:-2, 2:-2, 10] = True  # a slice of voxels never observed (grid edges aside)
        m.observed &= ~hole
        m.log_odds[hole] = 0
        L, c = smooth_log_odds(m, 1.0)
        assert c[hole].min() > 0.3
        agree = np.sign(L[hole]) == np.sign(_sphere_map().log_odds[hole])
        assert agree.mean() > 0.95  # all but voxels right at the sphere's surface
        V0, _ = extract_surface(m, sigma_voxels=0, min_certainty=1)
        V1, _ = extract_surface(m)
        assert len(V1) > len(V0)

    def test_nothing_occupied_gives_an_empty_mesh(self):
        m = _one(-1.0)
        V, F = extract_surface(m)
        assert V.shape == (0, 3) and F.shape == (0, 3)
