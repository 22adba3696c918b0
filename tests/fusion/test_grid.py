"""GridSpec, OccupancyParams, OccupancyMap: the grid, the update rule, queries."""

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.fusion import (
    MAX_VOXELS,
    GridSpec,
    OccupancyMap,
    OccupancyParams,
    log_odds,
    probability,
    roi_from_points,
)


class TestGridSpec:
    def test_aligned_origin_covers_the_box(self):
        spec = GridSpec.from_roi([0.0011, -0.0031, 0.5], [0.0201, 0.01, 0.52], 0.002)
        assert np.allclose(
            np.asarray(spec.origin) / 0.002, np.round(np.asarray(spec.origin) / 0.002)
        )
        assert np.all(spec.roi_min <= [0.0011, -0.0031, 0.5])
        assert np.all(spec.roi_max >= [0.0201, 0.01, 0.52])
        assert spec.shape == (11, 7, 10)  # x: 0 .. 0.022, y: -0.004 .. 0.010, z: 0.5 .. 0.52
        assert spec.n_voxels == 770

    @pytest.mark.parametrize("size", [0.0, -0.002, float("nan")])
    def test_voxel_size_must_be_positive(self, size):
        with pytest.raises(InputError, match="voxel_size"):
            GridSpec.from_roi([0, 0, 0], [1, 1, 1], size)

    def test_too_many_voxels_says_the_count_and_how_to_raise_it(self):
        with pytest.raises(InputError, match=r"125,000,000 voxels.*max_voxels = 30,000,000"):
            GridSpec.from_roi([0, 0, 0], [1, 1, 1], 0.002)
        assert MAX_VOXELS == 30_000_000
        spec = GridSpec.from_roi([0, 0, 0], [1, 1, 1], 0.002, max_voxels=125_000_000)
        assert spec.n_voxels == 125_000_000

    def test_empty_roi_is_an_error(self):
        with pytest.raises(InputError, match="empty"):
            GridSpec.from_roi([0, 0, 0], [1, 0, 1], 0.01)

    def test_flat_keys_and_centres(self):
        spec = GridSpec.from_roi([0, 0, 0], [0.01, 0.02, 0.03], 0.01)
        keys = spec.flat_keys([[0.005, 0.015, 0.025], [0.5, 0, 0], [-0.001, 0, 0]])
        assert keys.tolist() == [1 * 3 + 2, -1, -1]
        assert np.allclose(spec.centres([[0, 1, 2]]), [[0.005, 0.015, 0.025]])

    def test_roi_from_points_grows_the_box(self):
        lo, hi = roi_from_points([[0, 0, 0], [1, 2, 3]], 0.03)
        assert np.allclose(lo, -0.03) and np.allclose(hi, [1.03, 2.03, 3.03])
        with pytest.raises(InputError):
            roi_from_points(np.zeros((0, 3)))


class TestParams:
    def test_octomap_defaults(self):
        p = OccupancyParams()
        assert (p.prob_hit, p.prob_miss, p.clamp_min, p.clamp_max, p.occupied) == (
            0.7,
            0.4,
            0.12,
            0.97,
            0.5,
        )
        assert p.log_hit == pytest.approx(np.log(0.7 / 0.3))
        assert p.log_miss == pytest.approx(np.log(0.4 / 0.6))

    @pytest.mark.parametrize(
        "kw", [{"prob_hit": 0.4}, {"prob_miss": 0.6}, {"clamp_min": 0.6}, {"clamp_max": 1.0}]
    )
    def test_bad_rules(self, kw):
        with pytest.raises(InputError):
            OccupancyParams(**kw)

    def test_log_odds_inverse(self):
        p = np.array([0.12, 0.5, 0.97])
        assert np.allclose(probability(log_odds(p)), p)


class TestOccupancyMap:
    def _map(self):
        return OccupancyMap(GridSpec.from_roi([0, 0, 0], [0.01, 0.01, 0.01], 0.002))

    def test_updates_of_a_scan_are_summed_then_clamped(self):
        m = self._map()
        p = m.params
        m.integrate([0, 0, 0, 1], [p.log_hit] * 3 + [p.log_miss])
        assert m.log_odds.reshape(-1)[0] == pytest.approx(3 * p.log_hit)
        m.integrate([0] * 10, [p.log_hit] * 10)
        assert m.log_odds.reshape(-1)[0] == pytest.approx(p.log_max)
        m.integrate([1] * 20, [p.log_miss] * 20)
        assert m.log_odds.reshape(-1)[1] == pytest.approx(p.log_min)
        assert m.n_observed == 2 and m.n_occupied == 1

    def test_probability_at_unobserved_is_the_prior(self):
        m = self._map()
        m.integrate([0], [m.params.log_hit])
        probs = m.probability_at([[0.001, 0.001, 0.001], [0.005, 0.005, 0.005], [1, 1, 1]])
        assert probs[0] == pytest.approx(0.7) and probs[1] == 0.5 and probs[2] == 0.5

    def test_sparse_round_trip(self):
        m = self._map()
        m.integrate([3, 7, 100], [1.0, -1.0, 2.0])
        ijk, L = m.sparse()
        assert ijk.dtype == np.int32 and ijk.shape == (3, 3) and L.dtype == np.float32
        back = OccupancyMap.from_sparse(m.spec, ijk, L)
        assert np.array_equal(back.observed, m.observed)
        assert np.allclose(back.log_odds, m.log_odds)

    def test_keys_outside_the_grid(self):
        with pytest.raises(InputError, match="outside"):
            self._map().integrate([125], [1.0])
