"""Bayes histogram shape classifier (paper IV-A, eq. 6), its shipped models and its CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pointshape.cli import main
from pointshape.errors import DataFormatError, InputError
from pointshape.primitives import ShapeClassifier, default_model_path
from pointshape.sim.training import (
    SHAPE_CLASSES,
    evaluate_classifier,
    sample_cylinder,
    sample_rectangle,
    sample_sphere,
    train_classifier,
)

#: Targets and tolerances, in one place.
PAPER_TARGET = 0.97  # the paper reports 97.53 % over 3000 trials
EXTENDED_TARGET = 0.995
POSTERIOR_SUM = 1e-12
LIKELIHOOD_REPRO = 1e-12  # retrained vs shipped likelihoods


@pytest.fixture(scope="module")
def paper():
    return ShapeClassifier.load_default("paper")


@pytest.fixture(scope="module")
def extended():
    return ShapeClassifier.load_default("extended")


@pytest.fixture(scope="module")
def reports():
    """The paper's protocol (3000 trials, fresh seed 1) for both feature sets."""
    return {
        kind: evaluate_classifier(ShapeClassifier.load_default(kind), 3000)
        for kind in ("paper", "extended")
    }


def _noisy(pts, rng, frac=0.02):
    rms = np.sqrt(((pts - pts.mean(0)) ** 2).sum(1).mean())
    return pts + frac * rms * rng.standard_normal(pts.shape)


@pytest.fixture(scope="module")
def clear_shapes():
    rng = np.random.default_rng(7)
    return {
        "sphere": _noisy(sample_sphere(600, 0.05, rng), rng),
        "cylinder": _noisy(sample_cylinder(600, 0.03, 0.25, rng), rng),
        "plane": _noisy(sample_rectangle(600, 0.4, 0.25, rng), rng),
    }


# ----------------------------------------------------------------- shipped models
@pytest.mark.parametrize("kind", ["paper", "extended"])
def test_shipped_model_layout(kind):
    clf = ShapeClassifier.load_default(kind)
    assert clf.classes_ == SHAPE_CLASSES == ("sphere", "cylinder", "plane")
    assert clf.features == kind and clf.n_shapes_ == 20000 and clf.random_state == 0
    assert len(clf.likelihoods_) == (1 if kind == "paper" else 2)
    for like, counts in zip(clf.likelihoods_, clf.counts_, strict=True):
        assert like.shape == counts.shape == (3, 100, 100)
        np.testing.assert_allclose(like.sum(axis=(1, 2)), 1.0, atol=1e-12)
        assert (like > 0).all()  # Dirichlet smoothing
    assert int(clf.counts_[0].sum()) == 20000
    # the file holds no pickled object
    with np.load(default_model_path(kind), allow_pickle=False) as z:
        assert {"features", "random_state", "n_shapes", "block0_edges0"} <= set(z.files)


@pytest.mark.parametrize("kind", ["paper", "extended"])
def test_shipped_model_is_reproducible_from_its_seed(kind):
    shipped = ShapeClassifier.load_default(kind)
    again = train_classifier(kind, n_shapes=shipped.n_shapes_, random_state=shipped.random_state)
    for a, b in zip(again.counts_, shipped.counts_, strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(again.likelihoods_, shipped.likelihoods_, strict=True):
        np.testing.assert_allclose(a, b, rtol=LIKELIHOOD_REPRO, atol=0)


# ----------------------------------------------------------------- prediction
@pytest.mark.parametrize("kind", ["paper", "extended"])
def test_predicts_clear_shapes(kind, clear_shapes):
    clf = ShapeClassifier.load_default(kind)
    for label, pts in clear_shapes.items():
        post = clf.predict_proba(pts)
        assert post.shape == (3,)
        assert post.sum() == pytest.approx(1.0, abs=POSTERIOR_SUM)
        assert clf.predict(pts) == label
    many = clf.predict_proba(list(clear_shapes.values()))
    assert many.shape == (3, 3)
    assert clf.predict(list(clear_shapes.values())) == list(clear_shapes)


def test_bayes_rule_on_a_known_histogram():
    """One training shape per class, no blur: P(bin|s) = (n + a) / (N + a B), eq. 6."""
    alpha = 0.5
    X = np.array([[0.9, 0.9], [0.2, 0.2], [0.5, 0.001]])
    clf = ShapeClassifier("paper", smoothing=0.0, alpha=alpha).fit_features(X, [0, 1, 2])
    B = 100 * 100
    like_in, like_out = (1 + alpha) / (1 + alpha * B), alpha / (1 + alpha * B)
    expected = np.array([like_in, like_out, like_out]) / (like_in + 2 * like_out)
    np.testing.assert_allclose(clf.predict_proba_features(X[0]), expected, rtol=1e-12)
    # a bin no class has seen: the uniform prior comes back
    np.testing.assert_allclose(clf.predict_proba_features([0.5, 0.5]), [1 / 3] * 3, rtol=1e-12)


def test_support_flags_shapes_unlike_any_training_shape(extended, paper, clear_shapes):
    from pointshape.primitives import eigen_features

    for pts in clear_shapes.values():
        assert extended.unseen_features(eigen_features(pts, "extended")) == []
        assert extended.block_support(eigen_features(pts, "extended")).tolist() == [True, True]
    # a solid Gaussian blob is no surface: its radii spread like no training shape's
    blob = eigen_features(np.random.default_rng(0).normal(size=(500, 3)), "extended")
    assert extended.unseen_features(blob) == ["cv_radial", "cv_axial"]
    # a thick slab: e_min = 0.05 is neither a plane's (< 0.005) nor any cylinder's with e_mid 0.3
    assert paper.unseen_features([0.3, 0.05]) == ["e_mid", "e_min"]
    assert paper.block_support(np.array([[0.3, 0.05], [0.95, 0.9]])).tolist() == [[False], [True]]


def test_fit_on_clouds_with_names(clear_shapes):
    clouds, names = list(clear_shapes.values()) * 3, list(clear_shapes) * 3
    clf = ShapeClassifier("extended", smoothing=2.0).fit(clouds, names)
    assert clf.n_shapes_ == 9
    assert clf.predict(clear_shapes["cylinder"]) == "cylinder"


def test_save_load_round_trip(tmp_path, paper, clear_shapes):
    path = paper.save(tmp_path / "m.npz")
    again = ShapeClassifier.load(path)
    for pts in clear_shapes.values():
        np.testing.assert_array_equal(again.predict_proba(pts), paper.predict_proba(pts))
    assert again.n_shapes_ == paper.n_shapes_ and again.protocol == paper.protocol


# ----------------------------------------------------------------- the paper's protocol
@pytest.mark.parametrize(
    ("kind", "target"), [("paper", PAPER_TARGET), ("extended", EXTENDED_TARGET)]
)
def test_accuracy_targets_over_3000_trials(reports, kind, target):
    report = reports[kind]
    confusion = np.array(report["confusion"])
    assert confusion.shape == (3, 3) and (confusion.sum(axis=1) == 1000).all()
    assert report["accuracy"] == pytest.approx(np.trace(confusion) / 3000)
    assert report["accuracy"] >= target
    assert report["features"] == kind and report["trials"] == 3000


def test_paper_confusion_is_the_sphere_like_cylinder(reports):
    """Paper features: cylinders with h/(2r) near sqrt(6)/2 = 1.22 are taken for spheres."""
    paper, ext = reports["paper"], reports["extended"]
    near = [b for b in paper["cylinder_buckets"] if b["low"] == 1.15][0]
    assert near["accuracy"] < 0.5 and near["predicted"]["sphere"] > near["n"] / 2
    far = [b for b in paper["cylinder_buckets"] if b["low"] >= 2.0]
    assert all(b["accuracy"] > 0.98 for b in far)
    assert all(b["accuracy"] >= 0.95 for b in ext["cylinder_buckets"])


def test_evaluation_refuses_the_training_seed(paper):
    with pytest.raises(InputError, match="training seed"):
        evaluate_classifier(paper, 30, random_state=0)


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("points", "match"),
    [
        (np.ones((40, 3)), "identical"),
        (np.outer(np.arange(40.0), [1, 1, 0]), "collinear"),
        (np.zeros((3, 3)) + np.arange(3)[:, None], "at least 10 points, got 3"),
        (np.full((40, 3), np.nan), "NaN"),
    ],
)
def test_predict_bad_points(paper, points, match):
    with pytest.raises(InputError, match=match):
        paper.predict_proba(points)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"features": "curvy"}, "unknown feature kind"),
        ({"bins": 1}, "bins"),
        ({"alpha": 0.0}, "alpha"),
        ({"smoothing": -1.0}, "smoothing"),
        ({"bin_spacing": "log"}, "bin_spacing"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(InputError, match=match):
        ShapeClassifier(**kwargs).fit_features(np.zeros((3, 2)), [0, 1, 2])


def test_bad_training_data():
    clf = ShapeClassifier("paper")
    with pytest.raises(InputError, match=r"shape \(n_shapes, 2\)"):
        clf.fit_features(np.zeros((3, 4)), [0, 1, 2])
    with pytest.raises(InputError, match="3 rows but y has 2"):
        clf.fit_features(np.zeros((3, 2)), [0, 1])
    with pytest.raises(InputError, match="no training shapes of class plane"):
        clf.fit_features(np.zeros((2, 2)), [0, 1])
    with pytest.raises(InputError, match="unknown class labels"):
        clf.fit_features(np.zeros((3, 2)), ["sphere", "cube", "plane"])
    with pytest.raises(InputError, match="needs the class"):
        clf.fit([np.zeros((20, 3))])
    with pytest.raises(InputError, match="protocol must be"):
        train_classifier(protocol=5)
    with pytest.raises(InputError, match="protocol"):
        train_classifier(protocol={"colour": [0, 1]})
    with pytest.raises(InputError, match="not fitted"):
        ShapeClassifier().predict_proba(np.random.default_rng(0).normal(size=(20, 3)))


def test_load_bad_files(tmp_path, paper):
    with pytest.raises(DataFormatError, match="not found"):
        ShapeClassifier.load(tmp_path / "none.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(DataFormatError, match="not a classifier"):
        ShapeClassifier.load(tmp_path / "text.npz")
    # empty, truncated, or a single .npy array under an .npz name: errors, not crashes
    (tmp_path / "empty.npz").write_bytes(b"")
    good = paper.save(tmp_path / "good.npz").read_bytes()
    (tmp_path / "truncated.npz").write_bytes(good[: len(good) // 2])
    np.save(tmp_path / "array.npy", np.zeros(3))
    (tmp_path / "array.npy").rename(tmp_path / "array.npz")
    for name in ("empty.npz", "truncated.npz", "array.npz"):
        with pytest.raises(DataFormatError, match="not a classifier"):
            ShapeClassifier.load(tmp_path / name)
    np.savez(tmp_path / "partial.npz", format=np.array(1), features=np.array("paper"))
    with pytest.raises(DataFormatError, match="lacks key"):
        ShapeClassifier.load(tmp_path / "partial.npz")
    path = paper.save(tmp_path / "m.npz")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data["block0_likelihood"] = data["block0_likelihood"][:, :50]
    np.savez(tmp_path / "cut.npz", **data)
    with pytest.raises(DataFormatError, match="expected"):
        ShapeClassifier.load(tmp_path / "cut.npz")


# ----------------------------------------------------------------- real files and CLI
def test_real_plane_file(datasets, extended):
    from pointshape.cloud import points_of
    from pointshape.io.clouds import read_cloud

    pts = points_of(read_cloud(datasets / "pcl" / "sac_plane_test.pcd"))
    assert extended.predict(pts) == "plane"
    assert extended.predict_proba(pts)[2] > 0.99


def test_cli_classify_json(datasets, capsys):
    files = [
        datasets / "pcl" / "sac_plane_test.pcd",
        datasets / "pcl" / "noisy_slice_displaced.pcd",
    ]
    assert main(["classify", *map(str, files), "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert [r["file"] for r in rows] == list(map(str, files))
    assert rows[0]["label"] == "plane"
    # the real plane has ~730 points off it: its e_min is like no training plane's
    assert rows[0]["unseen_features"] == ["e_mid", "e_min"]
    for r in rows:
        assert set(r["posterior"]) == set(SHAPE_CLASSES) and r["n_points"] > 3000
        assert sum(r["posterior"].values()) == pytest.approx(1.0, abs=1e-5)


def test_cli_classify_bad_files(tmp_path, capsys):
    np.savetxt(tmp_path / "line.xyz", np.outer(np.arange(30.0), [1, 2, 3]))
    np.savetxt(tmp_path / "few.xyz", np.eye(3))
    np.savetxt(tmp_path / "ok.xyz", sample_sphere(300, 1.0, np.random.default_rng(0)))
    files = [tmp_path / n for n in ("line.xyz", "few.xyz", "missing.ply", "ok.xyz")]
    assert main(["classify", *map(str, files), "--json"]) == 2
    out = capsys.readouterr()
    rows = [json.loads(line) for line in out.out.strip().splitlines()]
    assert [r["label"] for r in rows] == ["cannot classify"] * 3 + ["sphere"]
    assert "collinear" in rows[0]["reason"]
    assert "at least 10 points, got 3" in rows[1]["reason"]
    assert "not found" in rows[2]["reason"]
    assert "3 of 4 files could not be classified" in out.err


def test_cli_evaluate_json(capsys):
    assert main(["evaluate", "classifier", "--trials", "300", "--json"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"accuracy", "confusion", "features", "trials"} <= set(last)
    assert last["trials"] == 300 and last["features"] == "paper"


def test_cli_train_and_use_model(tmp_path, capsys):
    out = tmp_path / "small.npz"
    assert (
        main(
            [
                "train-classifier",
                "--shapes",
                "300",
                "--seed",
                "5",
                "--out",
                str(out),
                "--features",
                "extended",
                "--json",
            ]
        )
        == 0
    )
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert info["n_shapes"] == 300 and info["seed"] == 5 and out.is_file()
    assert (
        main(
            [
                "evaluate",
                "classifier",
                "--model",
                str(out),
                "--features",
                "extended",
                "--trials",
                "30",
            ]
        )
        == 0
    )
    assert "accuracy" in capsys.readouterr().out
    # a model of the other kind is refused with the fix in the message
    assert main(["evaluate", "classifier", "--model", str(out), "--trials", "30"]) == 2
    assert "--features extended" in capsys.readouterr().err


def test_one_default_feature_set():
    """The class, its shipped model and the training share one default: "extended"."""
    import inspect

    from pointshape.primitives import DEFAULT_FEATURES

    assert DEFAULT_FEATURES == "extended"
    assert ShapeClassifier().features == DEFAULT_FEATURES
    assert ShapeClassifier.load_default().features == DEFAULT_FEATURES
    assert default_model_path().name == "shape_classifier_extended.npz"
    assert inspect.signature(train_classifier).parameters["features"].default == DEFAULT_FEATURES
