"""The top-level Python API resolves every advertised name and works array in, array out."""

import numpy as np

import pointshape


def test_every_advertised_name_resolves():
    for name in pointshape.__all__:
        assert getattr(pointshape, name) is not None


def test_readme_example(datasets):
    rec = pointshape.read_tracker(
        datasets / "wine_bottle" / "recording.txt", units="cm", sample_rate_hz=15
    )
    pcd = pointshape.recording_to_cloud(rec, sensor_offset_m=[0, 0, 0.006])
    shapes = pointshape.retrieve_shapes(pcd.point.positions.numpy())
    kinds = sorted(p.to_json()["type"] for p in shapes.primitives)
    assert kinds == ["cylinder", "cylinder"]
    radii = sorted(p.to_json()["radius"] for p in shapes.primitives)
    np.testing.assert_allclose(radii, [0.015, 0.037], atol=0.0015)
    proba = pointshape.ShapeClassifier.load_default().predict_proba(
        np.random.default_rng(0).normal(size=(500, 3)) * [0.05, 0.05, 0.001]
    )
    assert proba.shape == (3,) and np.argmax(proba) == 2  # a flat patch is a plane
