"""Objects: primitive geometry (signed distances, surfaces, areas), YAML loading and errors."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pointshape.errors import ConfigError, InputError
from pointshape.sim import (
    Box,
    Cylinder,
    Frustum,
    Plane,
    SimObject,
    Sphere,
    TorusSegment,
    load_object,
    object_from_mapping,
    resolve_object,
)

OBJECTS = Path(__file__).resolve().parents[2] / "configs" / "objects"
ALL_OBJECTS = sorted(p.stem for p in OBJECTS.glob("*.yaml"))
Z = np.array([0.0, 0.0, 1.0])
X = np.array([1.0, 0.0, 0.0])
ORIGIN = np.zeros(3)


def _cyl(**kw):
    args = dict(
        name="c",
        retrievable=True,
        share=None,
        center=ORIGIN,
        axis=Z,
        height=2.0,
        explore_range=(0.0, 1.0),
        radius=1.0,
    )
    args.update(kw)
    return Cylinder(**args)


def _frustum():
    return Frustum(
        "f",
        False,
        None,
        center=ORIGIN,
        axis=Z,
        height=2.0,
        explore_range=(0.0, 1.0),
        radius_bottom=2.0,
        radius_top=1.0,
    )


def _torus(margin=0.0, arc=180.0):
    return TorusSegment(
        "t",
        False,
        None,
        center=ORIGIN,
        axis=Z,
        arc_mid=X,
        major_radius=1.0,
        minor_radius=0.1,
        arc_deg=arc,
        arc_margin_deg=margin,
    )


def _sphere(polar=(0.0, 180.0)):
    return Sphere("s", True, None, center=ORIGIN, radius=1.0, axis=Z, polar_range_deg=polar)


def _box():
    return Box("b", False, None, center=ORIGIN, rotation=np.eye(3), size=np.array([2.0, 4.0, 6.0]))


def _plane():
    return Plane(
        "p",
        True,
        None,
        center=ORIGIN,
        normal=Z,
        axis_u=X,
        extent=(2.0, 4.0),
        thickness=0.2,
        rim_share=0.25,
    )


# --------------------------------------------------------------------------- signed distances


@pytest.mark.parametrize(
    "prim, point, expected",
    [
        (_sphere(), [2, 0, 0], 1.0),
        (_sphere(), [0, 0, 0], -1.0),
        (_cyl(), [2, 0, 0], 1.0),
        (_cyl(), [0, 0, 3], 2.0),
        (_cyl(), [2, 0, 3], math.sqrt(5.0)),
        (_cyl(), [0.5, 0, 0], -0.5),
        (_cyl(), [0, 0, 0], -1.0),
        (_frustum(), [3, 0, 0], 3.0 / math.sqrt(5.0)),
        (_frustum(), [0, 0, 2], 1.0),
        (_torus(), [1, 0, 0], -0.1),
        (_torus(), [1.5, 0, 0], 0.4),
        (_torus(), [0, 0, 0], 0.9),
        (_torus(), [-1, 0, 0], math.sqrt(2.0) - 0.1),  # nearest: an end of the arc
        (_box(), [3, 0, 0], 2.0),
        (_box(), [0, 0, 0], -1.0),
        (_box(), [2, 3, 4], math.sqrt(3.0)),
        (_plane(), [0, 0, 1], 0.9),
        (_plane(), [0, 0, 0], -0.1),
    ],
)
def test_sdf_known_answers(prim, point, expected):
    assert prim.sdf(np.array([point], dtype=float))[0] == pytest.approx(expected, abs=1e-12)


def test_sdf_rejects_bad_shape():
    with pytest.raises(InputError, match=r"shape \(n_points, 3\)"):
        _sphere().sdf(np.zeros((4, 2)))


@pytest.mark.parametrize("make", [_cyl, _frustum, _sphere, _torus])
def test_surface_points_lie_on_the_solid_with_outward_normals(make):
    prim = make()
    rng = np.random.default_rng(0)
    a = rng.uniform(-math.pi, math.pi, 200)
    if isinstance(prim, Sphere):
        b = rng.uniform(0.1, math.pi - 0.1, 200)
    elif isinstance(prim, TorusSegment):
        a = rng.uniform(-1.5, 1.5, 200)
        b = rng.uniform(-math.pi, math.pi, 200)
    else:
        b = rng.uniform(-0.9, 0.9, 200)
    points, normals = prim.surface(a, b)
    assert points.shape == normals.shape == (200, 3)
    np.testing.assert_allclose(prim.sdf(points), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # A small step along the normal goes out by that much.
    np.testing.assert_allclose(prim.sdf(points + 1e-3 * normals), 1e-3, atol=1e-9)


def test_box_faces_lie_on_the_box():
    box = _box()
    for k in range(3):
        for sign in (-1.0, 1.0):
            p, n = box.face(k, sign, np.array([0.1, -0.2]), np.array([0.3, 0.0]))
            np.testing.assert_allclose(box.sdf(p), 0.0, atol=1e-12)
            np.testing.assert_allclose(n[0], sign * np.eye(3)[k])


@pytest.mark.parametrize(
    "prim, expected",
    [
        (_cyl(), 2 * math.pi * 1.0 * 2.0),
        (_cyl(explore_range=(0.25, 0.75)), math.pi * 2.0),
        (_sphere(), 4 * math.pi),
        (_sphere((0.0, 90.0)), 2 * math.pi),
        (_torus(arc=360.0), 4 * math.pi**2 * 1.0 * 0.1),
        (_box(), 2 * (8 + 24 + 12)),
        (_plane(), 2 * 8 + 2 * 6 * 0.2),
        (_frustum(), math.pi * 3.0 * math.sqrt(5.0)),
    ],
)
def test_areas(prim, expected):
    assert prim.area() == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------------------- shipped object files


@pytest.mark.parametrize("name", ALL_OBJECTS)
def test_every_shipped_object_loads(name, objects_dir):
    obj = load_object(objects_dir / f"{name}.yaml")
    assert isinstance(obj, SimObject)
    assert obj.name == name
    assert obj.primitives
    np.testing.assert_allclose(obj.tracker2world, np.eye(4))


def test_required_objects_are_shipped():
    assert {
        "wine_bottle",
        "can",
        "tilted_can",
        "ball",
        "box",
        "mug",
        "board",
        "ball_on_post",
    } <= set(ALL_OBJECTS)


def test_wine_bottle_geometry(bottle):
    body, shoulder, neck = bottle.primitives
    assert (body.type, shoulder.type, neck.type) == ("cylinder", "frustum", "cylinder")
    assert body.radius == pytest.approx(0.037) and body.height == pytest.approx(0.21)
    assert neck.radius == pytest.approx(0.015) and neck.height == pytest.approx(0.09)
    assert body.retrievable and neck.retrievable and not shoulder.retrievable
    # The parts meet: body top = shoulder bottom, shoulder top = neck bottom.
    top = lambda p: p.center + p.height / 2 * p.axis  # noqa: E731
    bot = lambda p: p.center - p.height / 2 * p.axis  # noqa: E731
    np.testing.assert_allclose(top(body), bot(shoulder), atol=1e-12)
    np.testing.assert_allclose(top(shoulder), bot(neck), atol=1e-12)
    assert shoulder.radius_bottom == pytest.approx(body.radius)
    assert shoulder.radius_top == pytest.approx(neck.radius)


def test_pose_is_applied(objects_dir):
    can = load_object(objects_dir / "tilted_can.yaml").primitives[0]
    tilt = math.degrees(math.acos(can.axis @ Z))
    assert tilt == pytest.approx(25.0, abs=1e-9)
    assert np.linalg.norm(can.axis) == pytest.approx(1.0)
    # Local centre (0, 0, 0.0575) mapped by the pose.
    from pointshape.frames import matrix_from_euler_zyx

    R = matrix_from_euler_zyx([30.0, 25.0, 0.0], degrees=True)
    np.testing.assert_allclose(can.center, R @ [0, 0, 0.0575] + [0.40, 0.02, 0.03], atol=1e-12)


def test_board_and_mug_truth(objects_dir):
    board = load_object(objects_dir / "board.yaml").primitives[0]
    t = board.truth()
    assert t["type"] == "plane" and t["retrievable"] is True
    assert t["extent"] == [0.3, 0.2] and t["thickness"] == 0.015
    assert np.linalg.norm(t["normal"]) == pytest.approx(1.0)
    mug = load_object(objects_dir / "mug.yaml")
    handle = mug.primitives[mug.index("handle")]
    assert handle.truth()["type"] == "torus" and handle.truth()["retrievable"] is False


def test_resolve_object_by_name(objects_dir):
    assert resolve_object("wine_bottle") == objects_dir / "wine_bottle.yaml"
    with pytest.raises(ConfigError, match="known objects: .*wine_bottle"):
        resolve_object("no_such_object")


# --------------------------------------------------------------------------- config errors


def _write(tmp_path, text):
    p = tmp_path / "obj.yaml"
    p.write_text(textwrap.dedent(text))
    return p


GOOD = """\
name: thing
primitives:
  - type: sphere
    name: ball
    center: [0.4, 0.0, 0.1]
    radius: 0.05
"""


def test_minimal_object_loads(tmp_path):
    obj = load_object(_write(tmp_path, GOOD))
    assert obj.primitives[0].type == "sphere"
    assert obj.primitives[0].polar_range_deg == (15.0, 165.0)


def test_all_errors_at_once_with_file_line_and_key(tmp_path):
    p = _write(
        tmp_path,
        """\
        name: thing
        primitives:
          - type: cylinder
            name: body
            center: [0, 0, 0.1]
            radius: 3.7
            height: -1
            colour: red
          - type: cone
            name: x
        """,
    )
    with pytest.raises(ConfigError) as err:
        load_object(p)
    problems = err.value.problems
    assert f"{p}:6: primitives.0.radius: " in problems[0]  # 3.7 m: centimetres by mistake?
    assert any(f"{p}:7: primitives.0.height:" in m and "greater than 0" in m for m in problems)
    assert any(f"{p}:8: primitives.0.colour: unknown key" in m for m in problems)
    assert any(f"{p}:9: primitives.1:" in m and "'cone'" in m for m in problems)
    assert len(problems) == 4


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("radius: 0.05", "radius: 0.05\n    axis: [0, 0, 0]", "primitives.0.axis: .*non-zero"),
        (
            "radius: 0.05",
            "radius: 0.05\n    polar_range_deg: [90, 10]",
            "primitives.0.polar_range_deg: .*low < high",
        ),
        ("radius: 0.05", "radius: 0.05\n    share: 1.5", "primitives.0.share: .*less than 1"),
        ("[0.4, 0.0, 0.1]", "[0.4, 0.0]", r"primitives.0.center"),
        ("radius: 0.05", "radius: .nan", r"primitives.0.radius: .*finite"),
        ("radius: 0.05", "radius: fat", r"primitives.0.radius: .*valid number"),
    ],
)
def test_bad_primitive_values(tmp_path, old, new, expected):
    p = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError, match=f"{p}:\\d+: {expected}"):
        load_object(p)


def test_duplicate_names_and_bad_tracker2world(tmp_path):
    text = (
        GOOD
        + """\
  - type: sphere
    name: ball
    center: [0.4, 0.0, 0.3]
    radius: 0.05
tracker2world: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]
exploration:
  order: [ball, nope]
"""
    )
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_object(p)
    msgs = "\n".join(err.value.problems)
    assert f"{p}:8: primitives.1.name: duplicate primitive name 'ball'" in msgs
    assert f"{p}:11: tracker2world: Expected a proper rotation" in msgs
    assert f"{p}:13: exploration.order.1: no primitive named 'nope'" in msgs


def test_units_must_be_metres(tmp_path):
    p = _write(tmp_path, "units: cm\n" + GOOD)
    with pytest.raises(ConfigError, match=f"{p}:1: units: .*'m'"):
        load_object(p)


def test_missing_bad_and_non_mapping_files(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_object(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match=r"obj.yaml:2: invalid YAML"):
        load_object(_write(tmp_path, "name: [\n"))
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_object(_write(tmp_path, "- a\n- b\n"))
    with pytest.raises(ConfigError, match="<memory>:1: expected a mapping"):
        object_from_mapping([1, 2])


def test_tracker2world_is_kept(tmp_path):
    p = _write(
        tmp_path,
        GOOD + "tracker2world: [[0, -1, 0, 0.1], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n",
    )
    obj = load_object(p)
    np.testing.assert_allclose(obj.tracker2world[:3, 3], [0.1, 0, 0])
