"""Scores with known answers: completeness, accuracy, Brier score, ECE."""

from __future__ import annotations

import copy

import numpy as np
import open3d as o3d
import pytest

from pointshape.errors import InputError
from pointshape.evaluation import (
    calibration,
    near_mask,
    score_mesh,
    score_occupancy,
    score_points,
)


def _open3d_can(bottom: bool = True):
    """An independent mesh of the can: Open3D's own cylinder, not the scorer's truth mesh."""
    m = o3d.geometry.TriangleMesh.create_cylinder(radius=0.04, height=0.10, resolution=512, split=4)
    m.translate([0.4, 0.0, 0.05])
    if not bottom:
        v, t = np.asarray(m.vertices), np.asarray(m.triangles)
        keep = ~(v[t][:, :, 2] < 1e-9).all(axis=1)
        m.triangles = o3d.utility.Vector3iVector(t[keep])
    return m


class TestScoreMesh:
    def test_true_surface_scores_complete_and_exact(self, can_truth, tol):
        s = score_mesh(can_truth.mesh, can_truth)
        assert s["completeness"] == 1.0
        assert s["median_m"] < tol.zero_m and s["p90_m"] < tol.zero_m
        assert s["within_threshold"] == 1.0

    def test_independent_mesh_of_the_truth(self, can_truth, tol):
        s = score_mesh(_open3d_can(), can_truth)
        assert s["completeness"] == 1.0
        assert s["p90_m"] < tol.facet_m

    def test_the_bottom_face_is_not_needed(self, can_truth):
        assert score_mesh(_open3d_can(bottom=False), can_truth)["completeness"] == 1.0

    def test_shifted_5_mm_scores_low(self, can_truth):
        m = copy.deepcopy(can_truth.mesh)
        m.translate([0.005, 0.0, 0.0])
        s = score_mesh(m, can_truth)
        assert s["completeness"] < 0.6
        assert s["median_m"] > 0.002 and s["p90_m"] > 0.004
        assert s["within_threshold"] < 0.7

    def test_empty_mesh(self, can_truth):
        s = score_mesh(o3d.geometry.TriangleMesh(), can_truth)
        assert s["completeness"] == 0.0 and s["median_m"] is None and s["n_near"] == 0

    def test_half_the_surface(self, can_truth):
        """Only the side facing -y: completeness is the share of that half in the samples."""
        m = copy.deepcopy(can_truth.mesh)
        v, t = np.asarray(m.vertices), np.asarray(m.triangles)
        keep = v[t][:, :, 1].mean(axis=1) < 0.0
        m.triangles = o3d.utility.Vector3iVector(t[keep])
        s = score_mesh(m, can_truth)
        near_half = np.mean(can_truth.samples[:, 1] < 0.003)
        assert s["completeness"] == pytest.approx(near_half, abs=0.01)
        assert 0.45 < s["completeness"] < 0.6

    def test_far_surface_is_left_out_of_accuracy(self, can_truth):
        table = o3d.geometry.TriangleMesh.create_box(1.0, 1.0, 0.001)
        table.translate([-0.1, -0.5, -0.001])
        both = can_truth.mesh + table
        s = score_mesh(both, can_truth)
        assert s["median_m"] < 1e-5 and s["n_near"] < s["n_points"]


class TestScorePoints:
    def test_points_on_the_surface(self, can_truth):
        s = score_points(can_truth.samples[::2], can_truth)
        assert s["completeness"] == 1.0 and s["p90_m"] < 1e-5

    def test_points_5_mm_outside(self, can_truth):
        p = can_truth.samples.copy()
        r = np.hypot(p[:, 0] - 0.4, p[:, 1])
        side = r > 0.0399
        p[side, :2] = 0.4 * np.array([1, 0]) + (p[side, :2] - [0.4, 0]) * (0.045 / r[side, None])
        s = score_points(p[side], can_truth)
        assert s["completeness"] < 0.05  # no side point within 3 mm; the top rim is 5 mm off
        assert s["median_m"] == pytest.approx(0.005, abs=1e-4)

    def test_sparse_points_cover_little(self, can_truth):
        p = can_truth.samples[::500]
        s = score_points(p, can_truth)
        assert 0.05 < s["completeness"] < 0.9

    def test_nan_is_an_input_error(self, can_truth):
        with pytest.raises(InputError, match="NaN"):
            score_points(np.array([[np.nan, 0.0, 0.0]]), can_truth)


def test_near_mask_leaves_out_the_table_and_far_points(can_truth):
    p = np.array([[0.4, 0.0, 0.0005], [0.4, 0.0, 0.05], [0.7, 0.0, 0.05], [0.4, 0.059, 0.05]])
    assert near_mask(p, can_truth).tolist() == [False, True, False, True]


class TestCalibration:
    def test_perfect_probabilities(self):
        y = np.array([0, 1, 1, 0, 1], bool)
        s = calibration(y.astype(float), y)
        assert s["brier"] == 0.0 and s["ece"] == 0.0

    def test_known_values(self):
        s = calibration(np.full(10, 0.8), np.ones(10))
        assert s["brier"] == pytest.approx(0.04) and s["ece"] == pytest.approx(0.2)
        # calibrated but uninformative: ECE 0, Brier 0.25
        s = calibration(np.full(4, 0.5), np.array([0, 1, 0, 1]))
        assert s["brier"] == pytest.approx(0.25) and s["ece"] == pytest.approx(0.0)

    def test_bins(self):
        p = np.array([0.05, 0.05, 0.95, 1.0])
        y = np.array([0, 1, 1, 1])
        s = calibration(p, y)
        assert [b["n"] for b in s["bins"]] == [2, 2]
        assert s["ece"] == pytest.approx(0.5 * 0.45 + 0.5 * 0.025)

    def test_bad_probabilities(self):
        with pytest.raises(InputError, match=r"\[0, 1\]"):
            calibration(np.array([1.5]), np.array([1]))
        with pytest.raises(InputError, match="3 values"):
            calibration(np.zeros(3), np.zeros(2))


class TestScoreOccupancy:
    def _grid(self, truth, size=0.004):
        lo, hi = truth.bounds
        ax = [np.arange(a - 0.01, b + 0.01, size) for a, b in zip(lo, hi, strict=True)]
        return np.stack(np.meshgrid(*ax, indexing="ij"), -1).reshape(-1, 3)

    def test_grid_equal_to_the_truth_has_brier_0(self, can_truth):
        c = self._grid(can_truth)
        lo = np.where(can_truth.inside(c), 40.0, -40.0)
        s = score_occupancy(c, lo, can_truth)
        assert s["brier"] == pytest.approx(0.0, abs=1e-12) and s["ece"] < 1e-12
        assert s["n_occupied"] == s["n_truly_solid"] > 0

    def test_inverted_grid_has_brier_1(self, can_truth):
        c = self._grid(can_truth)
        lo = np.where(can_truth.inside(c), -40.0, 40.0)
        assert score_occupancy(c, lo, can_truth)["brier"] == pytest.approx(1.0)

    def test_clamped_probabilities(self, can_truth):
        """OctoMap's clamps 0.12 / 0.97 on a correct map: Brier from the clamps alone."""
        c = self._grid(can_truth)
        y = can_truth.inside(c)
        lo = np.where(y, np.log(0.97 / 0.03), np.log(0.12 / 0.88))
        s = score_occupancy(c, lo, can_truth)
        f = y.mean()
        assert s["brier"] == pytest.approx(f * 0.03**2 + (1 - f) * 0.12**2)
        assert s["ece"] == pytest.approx(f * 0.03 + (1 - f) * 0.12)
