"""``pointshape train-classifier``, ``classify`` and ``evaluate classifier``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from pointshape.cli.app import app, evaluate_app, print_json_line

#: Label printed for a file whose shape cannot be classified (the reason comes with it).
CANNOT_CLASSIFY = "cannot classify"


class FeatureChoice(StrEnum):
    paper = "paper"
    extended = "extended"


def _load_model(model: Path | None, features: FeatureChoice):
    from pointshape.errors import InputError
    from pointshape.primitives.classifier import ShapeClassifier

    if model is None:
        return ShapeClassifier.load_default(features.value)
    clf = ShapeClassifier.load(model)
    if clf.features != features.value:
        raise InputError(
            f"--model {model} uses {clf.features!r} features but --features is "
            f"{features.value!r}: pass --features {clf.features}"
        )
    return clf


@app.command("train-classifier")
def train_classifier(
    features: Annotated[FeatureChoice, typer.Option(help="Feature set.")] = FeatureChoice.paper,
    shapes: Annotated[
        int, typer.Option(min=30, max=10_000_000, help="Random synthetic training shapes.")
    ] = 20000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the training shapes.")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Model file (.npz); default ./shape_classifier_<features>.npz.",
        ),
    ] = None,
    json_: Annotated[bool, typer.Option("--json", help="Last line: one JSON object.")] = False,
) -> None:
    """Learn the Bayes histograms from random synthetic noisy shapes and save the model."""
    import time

    from pointshape.errors import InputError
    from pointshape.sim.training import train_classifier as train

    path = out if out is not None else Path(f"shape_classifier_{features.value}.npz")
    if path.suffix.lower() != ".npz":
        raise InputError(f"--out {path}: expected a .npz file name")
    t0 = time.perf_counter()
    clf = train(features.value, n_shapes=shapes, random_state=seed)
    seconds = time.perf_counter() - t0
    clf.save(path)
    if json_:
        print_json_line(
            {
                "model": str(path),
                "features": clf.features,
                "n_shapes": clf.n_shapes_,
                "seed": seed,
                "seconds": round(seconds, 3),
            }
        )
    else:
        typer.echo(
            f"trained the {clf.features!r} classifier on {clf.n_shapes_} random shapes "
            f"(seed {seed}) in {seconds:.2f} s"
        )
        typer.echo(f"model written to {path}")


def _classify_one(clf, path: Path) -> dict:
    import numpy as np

    from pointshape.cloud import points_of
    from pointshape.errors import PointshapeError
    from pointshape.io.clouds import read_cloud
    from pointshape.primitives.features import eigen_features
    from pointshape.primitives.matching import match_all

    try:
        pts = points_of(read_cloud(path))
        feats = eigen_features(pts, clf.features, covariance=False)
        post = clf.predict_proba_features(feats)
        cov = np.cov(pts.T, bias=True)
        distances = {k: round(m.distance, 4) for k, m in match_all(cov).items()}
    except PointshapeError as exc:
        # the row names the file: the reason leaves it out (but keeps a line number)
        reason = exc.format(path=exc.path != str(path))
        return {"file": str(path), "label": CANNOT_CLASSIFY, "posterior": None, "reason": reason}
    return {
        "file": str(path),
        "label": clf.classes_[int(np.argmax(post))],
        "posterior": {c: round(float(p), 6) for c, p in zip(clf.classes_, post, strict=True)},
        "n_points": int(pts.shape[0]),
        "features": clf.features,
        "unseen_features": clf.unseen_features(feats),
        "distances": distances,
    }


@app.command()
def classify(
    files: Annotated[list[Path], typer.Argument(help="Point files (.xyz .ply .pcd .csv ...).")],
    features: Annotated[FeatureChoice, typer.Option(help="Feature set.")] = FeatureChoice.extended,
    model: Annotated[
        Path | None,
        typer.Option(help="Model file from train-classifier (default: the shipped one)."),
    ] = None,
    json_: Annotated[
        bool, typer.Option("--json", help="One JSON object per file and line.")
    ] = False,
) -> None:
    """Classify each whole point file as sphere, cylinder or plane (Bayes posterior).

    A file that cannot be classified (missing, unreadable, too few points,
    all points identical, collinear) is reported with the label
    "cannot classify" and the reason; the exit status is then 2.
    """
    from pointshape.errors import InputError
    from pointshape.primitives.features import FEATURE_NAMES

    clf = _load_model(model, features)
    failed = 0
    for path in files:
        row = _classify_one(clf, path)
        if row["label"] == CANNOT_CLASSIFY:
            failed += 1
        if json_:
            print_json_line(row)
        elif row["posterior"] is None:
            typer.echo(f"error: {path}: {CANNOT_CLASSIFY}: {row['reason']}", err=True)
        else:
            post = ", ".join(f"{c} {p:.3f}" for c, p in row["posterior"].items())
            unseen = row["unseen_features"]
            note = ""
            if len(unseen) == len(FEATURE_NAMES[clf.features]):
                note = "; outside the training shapes: the posterior is the prior"
            elif unseen:
                note = f"; {'/'.join(unseen)} unlike any training shape"
            typer.echo(f"{path}: {row['label']} ({post}; {row['n_points']} points{note})")
    if failed:
        # A PointshapeError (not typer.Exit) so that the CLI's main() returns exit status 2.
        raise InputError(f"{failed} of {len(files)} files could not be classified")


def _print_report(r: dict) -> None:
    classes = r["classes"]
    typer.echo(
        f"{r['features']} features, {r['trials']} trials (seed {r['random_state']}; "
        f"trained on {r['n_shapes_train']} shapes, seed {r['train_random_state']})"
    )
    typer.echo(f"accuracy: {100 * r['accuracy']:.2f} %")
    typer.echo("confusion (rows: truth, columns: predicted):")
    typer.echo(f"{'':>10}" + "".join(f"{c:>10}" for c in classes))
    for c, row in zip(classes, r["confusion"], strict=True):
        typer.echo(f"{c:>10}" + "".join(f"{v:>10d}" for v in row))
    for title, key in (
        ("cylinders by h / (2 r)", "cylinder_buckets"),
        ("planes by b / a", "plane_buckets"),
        ("spheres by number of points", "sphere_buckets"),
    ):
        typer.echo(f"{title}:")
        for b in r[key]:
            hi = "inf" if b["high"] is None else f"{b['high']:g}"
            wrong = ", ".join(
                f"{n} as {c}" for c, n in b["predicted"].items() if n and c != key.split("_")[0]
            )
            rng = f"[{b['low']:g}, {hi})"
            typer.echo(
                f"  {rng:<12} {b['n']:5d} shapes {100 * b['accuracy']:7.2f} %"
                + (f"  ({wrong})" if wrong else "")
            )


@evaluate_app.command("classifier")
def evaluate_classifier_cmd(
    trials: Annotated[
        int, typer.Option(min=3, max=10_000_000, help="Random test shapes (classes in turn).")
    ] = 3000,
    features: Annotated[FeatureChoice, typer.Option(help="Feature set.")] = FeatureChoice.paper,
    seed: Annotated[
        int, typer.Option(min=0, help="Seed of the test shapes (not the training seed).")
    ] = 1,
    model: Annotated[
        Path | None,
        typer.Option(help="Model file from train-classifier (default: the shipped one)."),
    ] = None,
    json_: Annotated[bool, typer.Option("--json", help="Last line: one JSON object.")] = False,
) -> None:
    """Score the classifier on fresh random shapes (the paper: 3000 trials, 97.53 %)."""
    from pointshape.sim.training import evaluate_classifier

    clf = _load_model(model, features)
    report = evaluate_classifier(clf, trials, random_state=seed)
    if json_:
        print_json_line(report)
    else:
        _print_report(report)
