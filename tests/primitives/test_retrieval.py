"""Whole-shape retrieval on the simulator's shipped recordings (issue 3, "Done when").

Each recording is read with the tracker reader, the sensor-to-skin offset of its truth.json
is compensated from the recorded orientations, and ``retrieve_shapes`` must return exactly
the retrievable primitives of the truth: same types and count, radii within 1.5 mm, axes
and normals within 2 degrees.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.primitives.retrieval import retrieve_shapes

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
RADIUS_TOL = 1.5e-3  # metres (issue 3)
ANGLE_TOL = 2.0  # degrees (issue 3)
CENTER_TOL = 5e-3  # metres


def _folder(name: str) -> Path:
    return DATASETS / "wine_bottle" if name == "wine_bottle" else DATASETS / "objects" / name


def contact_cloud(name: str, offset: bool = True) -> tuple[np.ndarray, dict]:
    from pointshape.cloud import points_of
    from pointshape.io.tracker import read_tracker
    from pointshape.sources.tactile import recording_to_cloud

    folder = _folder(name)
    truth = json.loads((folder / "truth.json").read_text())
    rec = read_tracker(folder / "recording.txt", units="cm")
    pcd = recording_to_cloud(
        rec, np.asarray(truth["tracker2world"]), truth["sensor_offset_m"] if offset else None
    )
    return points_of(pcd), truth


def _angle_deg(a, b) -> float:
    c = abs(float(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b))
    return float(np.degrees(np.arccos(min(c, 1.0))))


@pytest.fixture(scope="module")
def results():
    cache = {}

    def get(name):
        if name not in cache:
            pts, truth = contact_cloud(name)
            cache[name] = (retrieve_shapes(pts), truth, pts)
        return cache[name]

    return get


@pytest.mark.parametrize("name", ["wine_bottle", "tilted_can", "ball", "board", "ball_on_post"])
def test_retrieves_the_truth(results, name):
    res, truth, _ = results(name)
    want = [p for p in truth["primitives"] if p["retrievable"]]
    got = res.primitives
    assert sorted(p.type for p in got) == sorted(p["type"] for p in want), (
        f"{name}: got {[p.type for p in got]}, want {[p['type'] for p in want]}"
    )
    for w in want:
        # the retrieved primitive of that type nearest to the true centre
        cands = [p for p in got if p.type == w["type"]]
        p = min(cands, key=lambda p: np.linalg.norm(p.center - w["center"]))
        assert np.linalg.norm(p.center - w["center"]) < 3 * CENTER_TOL, (name, w["name"])
        if "radius" in w:
            assert abs(p.radius - w["radius"]) < RADIUS_TOL, (name, w["name"], p.radius)
        if w["type"] == "cylinder":
            assert _angle_deg(p.axis, w["axis"]) < ANGLE_TOL, (name, w["name"], p.axis)
        if w["type"] == "plane":
            assert _angle_deg(p.normal, w["normal"]) < ANGLE_TOL
            # both faces of the board traced: one plane through the mid-surface
            assert abs((p.center - np.asarray(w["center"])) @ np.asarray(w["normal"])) < 1e-3
            assert p.thickness == pytest.approx(w["thickness"], abs=1.5e-3)
            np.testing.assert_allclose(sorted(p.extent), sorted(w["extent"]), atol=8e-3)


def test_wine_bottle_is_body_and_neck(results):
    res, truth, pts = results("wine_bottle")
    body, neck = sorted(res.primitives, key=lambda p: -p.radius)
    t = {p["name"]: p for p in truth["primitives"]}
    assert abs(body.radius - t["body"]["radius"]) < RADIUS_TOL
    assert abs(neck.radius - t["neck"]["radius"]) < RADIUS_TOL
    assert body.center[2] < neck.center[2]
    # the neck's centre lies on the body's axis (one bottle, two coaxial cylinders)
    off = (neck.center - body.center) - ((neck.center - body.center) @ body.axis) * body.axis
    assert np.linalg.norm(off) < 2e-3
    # the shoulder's points are not a primitive: most are unexplained or absorbed
    assert len(res.primitives) == 2
    assert res.n_unexplained > 0


def test_without_offset_compensation_radii_grow_by_the_offset():
    # tactile_shape.yaml's neutral default: the sensors ride 6 mm above the skin
    pts, truth = contact_cloud("tilted_can", offset=False)
    (can,) = retrieve_shapes(pts).primitives
    d = truth["sensor_offset_m"][2]
    assert can.radius == pytest.approx(truth["primitives"][0]["radius"] + d, abs=RADIUS_TOL)


def test_result_contract(results):
    res, _, pts = results("ball_on_post")
    assert res.labels_.shape == (len(pts),)
    assert res.outlier_mask.shape == (len(pts),) and res.outlier_mask.dtype == bool
    assert np.all(res.labels_[res.outlier_mask] == -1)
    assert res.n_outliers == int(res.outlier_mask.sum()) > 0
    assert set(np.unique(res.labels_)) == {-1, 0, 1}
    body = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert body["n_points"] == len(pts)
    keys = {
        "type",
        "center",
        "radius",
        "rotation",
        "euler_zyx",
        "scale",
        "posterior",
        "distances",
        "n_points",
        "std_errors",
        "components",
        "rms",
    }
    for p in body["primitives"]:
        assert keys <= set(p)
        assert set(p["posterior"]) == set(p["distances"]) == {"sphere", "cylinder", "plane"}
        assert sum(p["posterior"].values()) == pytest.approx(1.0)
        assert np.asarray(p["rotation"]).shape == (3, 3)
        assert len(p["euler_zyx"]) == 3 and len(p["scale"]) == 3
        assert p["components"] and all(isinstance(c, int) for c in p["components"])
        if p["type"] == "cylinder":
            assert {"axis", "height"} <= set(p) and {"radius", "axis_deg", "center"} <= set(
                p["std_errors"]
            )
            assert np.linalg.norm(p["axis"]) == pytest.approx(1.0)
    cyl = next(p for p in res.primitives if p.type == "cylinder")
    assert cyl.std_errors["radius"] < 1e-4 and cyl.std_errors["axis_deg"] < 0.5


def test_plane_entry(results):
    res, _, _ = results("board")
    (p,) = res.to_json()["primitives"]
    assert {"normal", "extent", "thickness"} <= set(p)
    assert "axis" not in p and "radius" not in p


def test_reproducible():
    pts, _ = contact_cloud("ball")
    a, b = retrieve_shapes(pts, random_state=1), retrieve_shapes(pts, random_state=1)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    assert a.to_json()["primitives"] == b.to_json()["primitives"]


def test_docstring_example():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(800, 3))
    ball = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
    res = retrieve_shapes(ball + rng.normal(0, 3e-4, ball.shape))
    assert [(p.type, round(p.radius, 3)) for p in res.primitives] == [("sphere", 0.05)]


def test_options_pass_through():
    pts, _ = contact_cloud("ball")
    res = retrieve_shapes(pts, outliers=False, merge={"noise": 5e-4}, features="paper")
    assert res.n_outliers == 0 and res.noise == 5e-4
    assert [p.type for p in res.primitives] == ["sphere"]


# ------------------------------------------------------------------ bad input
def test_bad_input():
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="Expected at least 10 points, got 5"):
        retrieve_shapes(rng.normal(size=(5, 3)))
    x = rng.normal(size=(100, 3))
    x[7, 2] = np.nan
    with pytest.raises(InputError, match="NaN"):
        retrieve_shapes(x)
    with pytest.raises(InputError, match="identical"):
        retrieve_shapes(np.ones((50, 3)))
    with pytest.raises(InputError, match="collinear"):
        retrieve_shapes(np.outer(np.linspace(0, 1, 50), [1.0, 0.5, 0.2]))
    with pytest.raises(InputError, match="shape \\(n_points, 3\\)"):
        retrieve_shapes(np.zeros((50, 2)))
    with pytest.raises(InputError, match="merge"):
        retrieve_shapes(rng.normal(size=(100, 3)), merge={"bogus": 1})
    with pytest.raises(InputError, match="outliers"):
        retrieve_shapes(rng.normal(size=(100, 3)), outliers="yes")


def test_coplanar_points_give_a_plane():
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(-0.1, 0.1, (400, 2)), np.zeros(400)])
    res = retrieve_shapes(x + rng.normal(0, 3e-4, x.shape))
    assert [p.type for p in res.primitives] == ["plane"]


def test_a_volume_cannot_be_classified():
    # points filling a cube are no surface: a documented empty result, not an error
    x = np.random.default_rng(2).uniform(-0.05, 0.05, (600, 3))
    res = retrieve_shapes(x, merge={"noise": 5e-4})
    assert res.primitives == []
    assert np.all(res.labels_ == -1)
    assert res.to_json()["primitives"] == []


def test_covariance_match_scale_uses_the_population_covariance():
    # 40 evenly spread points on a 50 mm sphere: their covariance (sum / N) is (r^2/3) I to
    # 0.1 %, so the matched scale is the radius; np.cov's N - 1 would give 1.3 % more
    from pointshape.primitives.model import Primitive
    from pointshape.primitives.retrieval import describe_primitive

    n = 40
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (3 - np.sqrt(5)) * i
    rho = np.sqrt(1 - z * z)
    pts = 0.05 * np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    q = describe_primitive(Primitive("sphere", center=np.zeros(3), radius=0.05), pts)
    np.testing.assert_allclose(q.scale, 0.05, rtol=1e-3)
    assert q.distances["sphere"] < 0.02


# -- one story per primitive (issue 11) --------------------------------------------------


def test_rotation_agrees_with_the_fitted_axis_by_default(results):
    for name in ("tilted_can", "board", "wine_bottle"):
        res, _, _ = results(name)
        for p in res.primitives:
            direction = p.axis if p.type == "cylinder" else p.normal
            assert _angle_deg(np.asarray(p.rotation)[:, 2], direction) < 1e-6
            np.testing.assert_allclose(np.linalg.det(p.rotation), 1.0, atol=1e-9)


def test_the_papers_eigenvector_start_is_kept(results):
    from pointshape.primitives.matching import match_covariance

    res, _, pts = results("tilted_can")
    eig = retrieve_shapes(pts, matching="eigen")
    for p in eig.primitives:
        own = match_covariance(
            np.cov(pts[eig.labels_ == eig.primitives.index(p)].T, bias=True), p.type
        )
        np.testing.assert_allclose(p.rotation, own.rotation, atol=1e-9)
        np.testing.assert_allclose(p.euler_zyx, own.euler_zyx, atol=1e-9)
    assert [p.type for p in eig.primitives] == [p.type for p in res.primitives]
    with pytest.raises(InputError, match="matching"):
        retrieve_shapes(pts, matching="pca")


def test_type_and_posterior_disagreement_is_explained():
    from pointshape.primitives.model import Primitive
    from pointshape.primitives.retrieval import describe_primitive

    class Fixed:  # a classifier that always says plane
        classes_ = ("sphere", "cylinder", "plane")

        def predict_proba(self, points):
            return np.array([0.0, 0.1, 0.9])

    rng = np.random.default_rng(0)
    th = rng.uniform(0, 0.6, 400)  # one side of a cylinder: a partial view
    pts = np.column_stack([0.04 * np.cos(th), 0.04 * np.sin(th), rng.uniform(0, 0.1, 400)])
    cyl = Primitive(
        "cylinder",
        center=np.array([0, 0, 0.05]),
        radius=0.04,
        axis=np.array([0.0, 0, 1]),
        height=0.1,
        rms=1e-4,
    )
    q = describe_primitive(cyl, pts, Fixed())
    assert q.notes and "posterior prefers plane" in q.notes[0]
    assert q.to_json()["notes"] == q.notes
    agree = describe_primitive(replace_type(cyl, "plane", pts), pts, Fixed())
    assert agree.notes == [] and "notes" not in agree.to_json()


def replace_type(cyl, shape, pts):
    from pointshape.primitives.fitting import fit_plane

    assert shape == "plane"
    return fit_plane(pts)


def test_second_pass_only_adds_and_is_checked(results):
    """The second pass keeps the first pass's primitives (the wine bottle leaves 14 % of
    its inliers unexplained, its shoulder: the pass runs and adds nothing); it runs only
    where the first leaves a tenth of the inliers unexplained (the tilted can: 0.2 %)."""
    assert retrieve_shapes(results("tilted_can")[2]).second_pass is None
    two, _, pts = results("wine_bottle")  # the defaults
    res = retrieve_shapes(pts, passes=1)
    assert two.second_pass is not None and res.second_pass is None
    assert retrieve_shapes(pts, min_unexplained=0.2).second_pass is None
    assert len(two.primitives) == len(res.primitives) == 2
    assert [p.type for p in two.primitives][: len(res.primitives)] == [
        p.type for p in res.primitives
    ]
    assert two.labels_.shape == res.labels_.shape
    assert set(np.unique(two.labels_)) <= set(range(-1, len(two.primitives)))
    with pytest.raises(InputError, match="passes"):
        retrieve_shapes(pts, passes=3)
    with pytest.raises(InputError, match="min_unexplained"):
        retrieve_shapes(pts, min_unexplained=1.5)


@pytest.mark.parametrize("rate_hz, seed", [(15, 1), (15, 6), (240, 3)])
def test_a_mug_handle_traced_often_is_no_cylinder(rate_hz, seed):
    """Issue 11 item 3: the simulated mug on held-out seeds (not the shipped recording's
    seed 0). Its handle is a torus; a patch of it came out as a cylinder of r 7.0-7.1 mm
    (102-1,648 points, 240 Hz: 1,648, as the issue's 1,529). Each slice of that patch is
    round, but the slice centres leave the straight axis by 0.1-0.24 of the radius (0.00
    on the body): only the body (r 40 mm) is a cylinder."""
    from pointshape.sim import load_object, simulate_exploration

    obj = load_object(DATASETS.parent / "configs" / "objects" / "mug.yaml")
    sim = simulate_exploration(obj, duration_s=60, rate_hz=rate_hz, seed=seed)
    pts = sim.contacts_from_recording()
    body = next(p for p in sim.truth["primitives"] if p["type"] == "cylinder")
    res = retrieve_shapes(pts)
    (cyl,) = [p for p in res.primitives if p.type == "cylinder"]
    assert abs(cyl.radius - body["radius"]) < RADIUS_TOL
    assert _angle_deg(cyl.axis, body["axis"]) < ANGLE_TOL
    if rate_hz == 240:  # the test can fail: without the profile check, the handle is one
        loose = retrieve_shapes(pts, merge={"max_radius_change": None})
        small = [p for p in loose.primitives if p.type == "cylinder" and p.radius < 0.01]
        assert len(small) == 1 and small[0].n_points > 1000
