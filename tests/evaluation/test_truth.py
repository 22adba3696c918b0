"""The true shape rebuilt from truth.json: surface, support, samples, inside test."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pointshape.errors import DataFormatError
from pointshape.evaluation import load_truth, surface_mesh
from pointshape.sim.objects import load_object

from .conftest import can_object


def test_can_surface_area_and_support(can_truth):
    area = can_truth.mesh.get_surface_area()
    r, h = 0.04, 0.10
    assert area == pytest.approx(2 * math.pi * r * h + 2 * math.pi * r * r, rel=1e-3)
    assert can_truth.support_z == pytest.approx(0.0, abs=1e-12)
    # the bottom face is left out of the samples, the top is in
    z = can_truth.samples[:, 2]
    assert z.min() > 1e-4
    top = np.mean(z > h - 1e-6)
    assert top == pytest.approx(r * r / (r * r + 2 * r * h), abs=0.01)


def test_samples_lie_on_the_surface(can_truth):
    d = can_truth.object.sdf(can_truth.samples)
    assert np.abs(d).max() < 1e-5


def test_bottle_inner_faces_are_left_out(tmp_path):
    """The body's top and the shoulder's bottom coincide inside the bottle: not surface."""
    truth = load_truth("datasets/wine_bottle/truth.json")
    s = truth.samples
    r = np.hypot(s[:, 0] - 0.4, s[:, 1])
    at_seam = (np.abs(s[:, 2] - 0.21) < 1e-6) & (r < 0.036)
    assert not at_seam.any()
    bottle = load_object("configs/objects/wine_bottle.yaml")
    # area: lateral body + shoulder + neck + the neck's top disc (bottom left out)
    expected = (
        2 * math.pi * 0.037 * 0.21
        + math.pi * (0.037 + 0.015) * math.hypot(0.04, 0.022)
        + 2 * math.pi * 0.015 * 0.09
        + math.pi * 0.015**2
    )
    sample_area = len(s) / 2.0 / 1e6  # 2 samples per mm^2
    assert sample_area == pytest.approx(expected, rel=0.02)
    assert np.abs(bottle.sdf(s)).max() < 1e-5


def test_inside_counts_the_support_as_solid(can_truth):
    p = np.array([[0.4, 0.0, 0.05], [0.5, 0.0, 0.05], [0.6, 0.0, -0.01], [0.4, 0.0, 0.2]])
    assert can_truth.inside(p).tolist() == [True, False, True, False]


def test_truth_of_every_shipped_session_rebuilds_its_solid():
    for folder, obj in [
        ("datasets/wine_bottle/truth.json", "wine_bottle"),
        ("datasets/wine_bottle/stereo/truth.json", "wine_bottle"),
        ("datasets/objects/mug/truth.json", "mug"),
        ("datasets/objects/box/truth.json", "box"),
        ("datasets/objects/board/truth.json", "board"),
        ("datasets/objects/ball/truth.json", "ball"),
    ]:
        truth = load_truth(folder)
        ref = load_object(f"configs/objects/{obj}.yaml")
        p = np.random.default_rng(0).normal(0.0, 0.06, (5000, 3)) + ref.center
        np.testing.assert_allclose(truth.object.sdf(p), ref.sdf(p), atol=1e-8)


def test_surface_mesh_of_a_torus_handle_is_on_the_solid():
    mug = load_object("configs/objects/mug.yaml")
    mesh = surface_mesh(mug)
    v, t = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    c = v[t].mean(axis=1)
    assert np.percentile(np.abs(mug.sdf(c)), 99) < 1e-4


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "truth file not found"),
        ("{not json", "not valid JSON"),
        ('{"object": "x"}', "no 'primitives' list"),
        ('{"primitives": []}', "the list is empty"),
        ('{"primitives": [{"type": "cylinder", "center": [0, 0]}]}', "primitives.0.center"),
        ('{"primitives": [{"type": "blob"}]}', "primitives.0.type"),
    ],
)
def test_bad_truth_files_name_the_file(tmp_path, content, message):
    path = tmp_path / "truth.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(DataFormatError, match=message) as exc:
        load_truth(path)
    assert str(path) in str(exc.value)


def test_can_object_is_what_the_fixture_says():
    assert can_object().sdf(np.array([[0.44, 0.0, 0.05]]))[0] == pytest.approx(0.0, abs=1e-12)
    assert json.dumps(can_object().primitives[0].truth())
