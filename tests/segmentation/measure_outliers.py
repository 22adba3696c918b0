"""Measure the mixture outlier rules: recall and false positives per kind of outlier.

Run: ``.venv/bin/python tests/segmentation/measure_outliers.py`` (numbers quoted in
docs/segmentation.md). Not a test (pytest does not collect it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from conftest import cylinder_trace

from pointshape.segmentation import MDLGaussianMixture, mixture_outliers

ROOT = Path(__file__).resolve().parents[2]


def summarise(name, runs):
    recalls = [r for r, _, _ in runs]
    fps = [f for _, f, _ in runs]
    kinds: dict[str, list[float]] = {}
    for _, _, per in runs:
        for k, v in per.items():
            kinds.setdefault(k, []).append(v)
    per_kind = ", ".join(f"{k} {np.mean(v):.2f}" for k, v in sorted(kinds.items()))
    print(
        f"{name}: recall mean {np.mean(recalls):.3f} (min {min(recalls):.3f}); false positives "
        f"mean {100 * np.mean(fps):.2f}% (max {100 * max(fps):.2f}%); recall per kind: {per_kind}"
    )


def score(mask, is_outlier, kind):
    per = {}
    for k in np.unique(kind[is_outlier]):
        sel = is_outlier & (kind == k)
        per[str(k)] = (mask & sel).sum() / sel.sum()
    recall = (mask & is_outlier).sum() / is_outlier.sum()
    return recall, (mask & ~is_outlier).sum() / (~is_outlier).sum(), per


def main() -> None:
    for taps in (0, 4):
        runs = []
        for seed in range(10):
            X, is_outlier, kind = cylinder_trace(seed, taps=taps)
            gmm = MDLGaussianMixture().fit(X)
            runs.append(score(mixture_outliers(gmm, X), is_outlier, kind))
        summarise(f"cylinder trace, seeds 0-9, {taps} taps", runs)

    folder = ROOT / "datasets" / "wine_bottle"
    if (folder / "recording.txt").exists():
        from pointshape.io.tracker import read_tracker

        truth = json.loads((folder / "truth.json").read_text())
        rec = read_tracker(folder / "recording.txt", units=truth["recording"]["units"])
        n = len(rec.position)
        is_outlier = np.zeros(n, dtype=bool)
        kind = np.full(n, "surface", dtype=object)
        for iv in truth["outlier_intervals_s"]:
            sel = (
                (rec.station == iv["station"])
                & (rec.frame >= iv["start_frame"])
                & (rec.frame <= iv["end_frame"])
            )
            is_outlier |= sel
            kind[sel] = iv["kind"]
        gmm = MDLGaussianMixture().fit(rec.position)
        mask = mixture_outliers(gmm, rec.position)
        counts = {
            str(k): f"{(mask & (kind == k)).sum()}/{(kind == k).sum()}" for k in np.unique(kind)
        }
        print(f"datasets/wine_bottle (sensor positions, K={gmm.n_components_}): flagged {counts}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
