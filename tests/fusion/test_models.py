"""Sensor models on cases with known answers: a single ray, a plane at known depth, a
finger path through free space, a finger sliding on a plane."""

import numpy as np
import pytest

from pointshape.calibration.rig import StereoRig
from pointshape.errors import InputError
from pointshape.fusion import (
    GridSpec,
    StereoModel,
    TouchModel,
    extract_surface,
    stereo_map,
    touch_map,
)
from pointshape.sources.stereo import RayBundle, depth_sigma, rays_from_disparity
from pointshape.sources.tactile import (
    ContactSet,
    SweptVolume,
    select_contacts,
    touch_evidence,
)

VOXEL = 0.002
#: A surface found by marching cubes lies within this of where it should be (metres).
SURFACE_TOL = 0.0015
#: The stereo surface of a plane at known depth (the centre_shift calibration).
PLANE_TOL = 0.0005


def _spec(lo=(0.0, -0.02, -0.02), hi=(0.1, 0.02, 0.02)):
    return GridSpec.from_roi(lo, hi, VOXEL)


def _value(m, point):
    key = m.spec.flat_keys(np.asarray([point]))[0]
    return m.observed.reshape(-1)[key], float(m.log_odds.reshape(-1)[key])


class TestSingleRay:
    """One ray along +x from x = -0.5 (outside the grid) ending at x = 0.05."""

    def _map(self, **kw):
        rays = RayBundle([[-0.5, 0.001, 0.001]], [[0.051, 0.001, 0.001]], [0.001])
        return stereo_map(rays, _spec(), model=StereoModel(behind_m=0.0, centre_shift=0, **kw))

    def test_free_before_the_hit_occupied_at_it_unknown_beyond(self):
        m = self._map()
        for x in (0.001, 0.02, 0.04):
            obs, L = _value(m, (x, 0.001, 0.001))
            # one crossing of a voxel along its edge: 1 / (mean chord 2/3) = 1.5 misses
            assert obs and L == pytest.approx(1.5 * m.params.log_miss, rel=0.05)
        obs, L = _value(m, (0.051, 0.001, 0.001))
        assert obs and L > 0
        obs, _ = _value(m, (0.06, 0.001, 0.001))
        assert not obs
        # nothing off the ray
        obs, _ = _value(m, (0.02, 0.011, 0.001))
        assert not obs

    def test_the_hit_is_spread_by_sigma(self):
        narrow = RayBundle([[-0.5, 0.001, 0.001]], [[0.051, 0.001, 0.001]], [0.0005])
        wide = RayBundle([[-0.5, 0.001, 0.001]], [[0.051, 0.001, 0.001]], [0.004])
        spec = _spec()
        f_n, h_n = StereoModel(behind_m=0).evidence(narrow, spec)
        f_w, h_w = StereoModel(behind_m=0).evidence(wide, spec)
        assert h_n.sum() == pytest.approx(1.0, abs=0.02)
        assert h_w.sum() == pytest.approx(1.0, abs=0.02)
        assert (h_w > 0.01).sum() > 3 * (h_n > 0.01).sum()

    def test_behind_evidence(self):
        m = stereo_map(
            RayBundle([[-0.5, 0.001, 0.001]], [[0.051, 0.001, 0.001]], [0.001]),
            _spec(),
            model=StereoModel(behind_m=0.02, behind_weight=0.5, centre_shift=0),
        )
        obs, L = _value(m, (0.065, 0.001, 0.001))
        assert obs and L == pytest.approx(0.5 * m.params.log_hit, rel=0.05)
        obs, _ = _value(m, (0.075, 0.001, 0.001))
        assert not obs

    def test_a_wall_far_behind_costs_one_clip(self):
        """A ray to a wall 1 m behind the grid carves its way through and stops at the box."""
        rays = RayBundle([[-0.5, 0.001, 0.001]], [[1.5, 0.001, 0.001]], [0.05])
        f, h = StereoModel().evidence(rays, _spec())
        assert f.sum() == pytest.approx(1.5 * 0.1 / VOXEL, rel=0.02) and h.sum() == 0

    def test_bad_bundles(self):
        with pytest.raises(InputError):
            RayBundle(np.zeros((2, 3)), np.ones((3, 3)), np.ones(3))
        with pytest.raises(InputError, match="sigma_depth"):
            RayBundle(np.zeros((1, 3)), np.ones((1, 3)), [0.0])


def _rig(**kw):
    K = [[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]]
    return StereoRig(
        image_size=(64, 48),
        K_left=K,
        dist_left=[0] * 5,
        K_right=K,
        dist_right=[0] * 5,
        R=np.eye(3),
        T=[-0.1, 0, 0],
        **kw,
    )


class TestPlaneAtKnownDepth:
    """A constant disparity is a fronto-parallel plane at z = f B / d."""

    def test_rays_and_their_sigma(self):
        rig = _rig()
        f, B = rig.rectification.focal_px, rig.rectification.baseline_m
        d = np.full((48, 64), 20.0, dtype=np.float32)
        rays = rays_from_disparity(d, rig, sigma_d_px=0.5)
        z = f * B / 20.0
        assert len(rays) == 48 * 64
        assert np.allclose(rays.origins, 0.0)
        assert np.allclose(rays.endpoints[:, 2], z, atol=1e-9)
        sigma_z = depth_sigma(z, f, B, 0.5)
        assert sigma_z == pytest.approx(z * z * 0.5 / (f * B))
        r = np.linalg.norm(rays.endpoints, axis=1)
        assert np.allclose(rays.sigma_depth, sigma_z * r / z)

    def test_the_mesh_lies_on_the_plane(self):
        K = [[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]]
        rig = StereoRig((320, 240), K, [0] * 5, K, [0] * 5, np.eye(3), [-0.1, 0, 0])
        d = np.full((240, 320), 80.0, dtype=np.float32)  # 1.25 mm pixels at 0.5 m
        rays = rays_from_disparity(d, rig, sigma_d_px=0.25)
        z = rig.rectification.focal_px * rig.rectification.baseline_m / 80.0
        spec = GridSpec.from_roi([-0.05, -0.04, z - 0.1], [0.05, 0.04, z + 0.03], VOXEL)
        m = stereo_map(rays, spec)
        V, F = extract_surface(m)
        assert len(F) > 100
        centre = (np.abs(V[:, 0]) < 0.02) & (np.abs(V[:, 1]) < 0.02)
        assert abs(np.median(V[centre, 2]) - z) < PLANE_TOL
        # faces point out of the object, toward the camera (-z)
        a, b, c = (V[F[:, i]] for i in range(3))
        assert np.cross(b - a, c - a)[:, 2].sum() < 0

    def test_world_pose_moves_the_rays(self):
        T = np.eye(4)
        T[:3, 3] = [1.0, 2.0, 3.0]
        rays = rays_from_disparity(np.full((48, 64), 20.0, np.float32), _rig(camera_left2world=T))
        assert np.allclose(rays.origins, [1, 2, 3])
        assert np.allclose(rays.endpoints[:, 2], 3 + 100 * 0.1 / 20)

    def test_no_valid_pixel_gives_no_ray(self):
        rays = rays_from_disparity(np.full((48, 64), np.nan, np.float32), _rig())
        assert len(rays) == 0
        m = stereo_map(rays, _spec())
        assert m.n_observed == 0


class TestFingerPath:
    def test_a_path_through_free_space_is_free_only(self):
        swept = SweptVolume([[0.01, 0.0, 0.0]], [[0.09, 0.0, 0.0]], [0.004])
        empty = ContactSet(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        m = touch_map(empty, swept, _spec())
        assert m.n_occupied == 0 and m.n_observed > 0
        obs, L = _value(m, (0.05, 0.0001, 0.0001))
        assert obs and L < 0
        obs, _ = _value(m, (0.05, 0.003, 0.0001))  # inside the capsule
        assert obs
        obs, _ = _value(m, (0.05, 0.007, 0.0001))  # outside it
        assert not obs

    def test_a_finger_sliding_on_a_plane(self):
        """Sensor 6 mm above z = 0, its +z pointing down (into the plane), moving along x."""
        n = 60
        x = np.linspace(0.01, 0.09, n)
        contacts = np.stack([x, np.zeros(n), np.zeros(n)], axis=1)
        euler = np.tile([0.0, 0.0, 180.0], (n, 1))  # roll 180 deg: sensor +z = world -z
        C, S = touch_evidence(
            contacts,
            euler,
            [0, 0, 0.006],
            np.ones(n, int),
            np.arange(n) / 15.0,
            np.ones(n, bool),
        )
        assert np.allclose(C.normals, [0, 0, -1])
        assert np.allclose(S.starts[:, 2], 0.006)  # the sensor path, 6 mm up
        assert 0.0002 < C.sigma.min() and C.sigma.max() < 0.002
        m = touch_map(C, S, _spec())
        assert _value(m, (0.05, 0.0001, 0.005))[1] < 0  # above: free (the finger)
        assert _value(m, (0.05, 0.0001, -0.005))[1] > 0  # below: occupied
        V, F = extract_surface(m)
        near = np.abs(V[:, 0] - 0.05) < 0.02
        assert near.sum() > 10
        assert np.median(np.abs(V[near, 2])) < SURFACE_TOL

    def test_samples_in_the_air_are_not_hits(self):
        n = 10
        C, S = touch_evidence(
            np.zeros((n, 3)) + [0.05, 0, 0],
            np.zeros((n, 3)),
            [0, 0, 0.006],
            np.ones(n, int),
            np.arange(n) / 15.0,
            np.zeros(n, bool),
        )
        assert len(C) == 0 and len(S) > 0

    def test_bad_touch_input(self):
        with pytest.raises(InputError):
            touch_evidence(np.zeros((3, 3)), np.zeros((2, 3)), [0, 0, 0], [1] * 3, [0] * 3, [1] * 3)
        with pytest.raises(InputError):
            TouchModel(ball_m=-1)
        with pytest.raises(InputError):
            SweptVolume(np.zeros((1, 3)), np.zeros((1, 3)), [-0.1])


class TestSelectContacts:
    def test_a_resting_hand_far_from_the_object_is_dropped(self):
        trace = np.stack([np.linspace(0, 0.05, 30), np.zeros(30), np.zeros(30)], axis=1)
        handle = np.stack([0.05 + np.linspace(0.004, 0.03, 10), np.zeros(10), np.zeros(10)], 1)
        rest = np.tile([[0.3, 0.2, 0.1]], (20, 1))
        pts = np.vstack([trace, handle, rest])
        cand = np.ones(len(pts), bool)
        anchors = np.r_[np.ones(30, bool), np.zeros(30, bool)]
        mask = select_contacts(pts, cand, anchors, near_m=0.005)
        assert mask[:40].all() and not mask[40:].any()  # the handle is linked by its chain
        assert not select_contacts(pts, np.zeros(len(pts), bool), anchors).any()


class TestHitBeatsMiss:
    def test_a_hit_voxel_takes_no_free_update_from_the_scan(self):
        """OctoMap's rule: a ray ending in a voxel other rays pass through."""
        ends = [[0.051, 0.001, 0.001], [0.091, 0.001, 0.001], [0.091, 0.001, 0.001]]
        rays = RayBundle([[-0.5, 0.001, 0.001]] * 3, ends, [0.0005] * 3)
        spec = _spec()
        soft = stereo_map(rays, spec, model=StereoModel(behind_m=0, centre_shift=0))
        octo = stereo_map(
            rays, spec, model=StereoModel(behind_m=0, centre_shift=0, hit_beats_miss=True)
        )
        _, l_soft = _value(soft, (0.051, 0.001, 0.001))
        _, l_octo = _value(octo, (0.051, 0.001, 0.001))
        assert l_octo > l_soft
        assert l_octo > 0.8 * octo.params.log_hit  # (most of) the hit, no miss
