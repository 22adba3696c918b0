"""Map files: the .npz contract, the occupied-centre PLY, OctoMap's .bt."""

import numpy as np
import pytest

from pointshape.errors import DataFormatError
from pointshape.fusion import (
    GridSpec,
    OccupancyMap,
    read_occupancy_npz,
    write_occupancy_bt,
    write_occupancy_npz,
    write_occupied_ply,
)


def _map():
    spec = GridSpec.from_roi([0.1, 0.2, 0.3], [0.12, 0.22, 0.32], 0.002)
    m = OccupancyMap(spec)
    m.integrate([0, 1, 2, 999], [2.0, -1.0, 0.5, 3.0])
    return m


def test_npz_contract(tmp_path):
    m = _map()
    path = write_occupancy_npz(tmp_path / "x_occupancy.npz", m)
    with np.load(path) as z:
        assert z["origin"].shape == (3,) and np.allclose(z["origin"], m.spec.origin)
        assert z["voxel_size"].shape == () and float(z["voxel_size"]) == 0.002
        assert z["ijk"].dtype == np.int32 and z["ijk"].shape == (4, 3)
        assert z["log_odds"].dtype == np.float32 and z["log_odds"].shape == (4,)
        centres = z["origin"] + (z["ijk"] + 0.5) * z["voxel_size"]
        assert np.allclose(centres, m.spec.centres(np.argwhere(m.observed)))
    back = read_occupancy_npz(path)
    assert back.spec == m.spec and back.params == m.params
    assert np.array_equal(back.observed, m.observed)
    assert np.allclose(back.log_odds, m.log_odds)


def test_npz_errors(tmp_path):
    with pytest.raises(DataFormatError, match="not found"):
        read_occupancy_npz(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, origin=np.zeros(3))
    with pytest.raises(DataFormatError, match="lacks"):
        read_occupancy_npz(bad)


def test_occupied_ply_has_probabilities(tmp_path):
    import open3d as o3d

    m = _map()
    path = write_occupied_ply(tmp_path / "occ.ply", m)
    pcd = o3d.t.io.read_point_cloud(str(path))
    assert len(pcd.point.positions) == m.n_occupied == 3
    prob = pcd.point["probability"].numpy().reshape(-1)
    assert np.all(prob > 0.5)
    assert np.allclose(np.sort(prob), np.sort(m.probability[m.occupied]), atol=1e-6)


def test_bt_is_read_by_octomap(tmp_path):
    import octomap

    m = _map()
    path = write_occupancy_bt(tmp_path / "fused.bt", m)
    tree = octomap.OcTree(0.1)
    assert tree.readBinary(str(path).encode())
    assert tree.getResolution() == pytest.approx(0.002)
    for ijk, occupied in (([0, 0, 0], True), ([0, 0, 1], False)):
        node = tree.search(m.spec.centres([ijk])[0])
        assert tree.isNodeOccupied(node) == occupied
