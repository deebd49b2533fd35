"""The FAST threshold that gives about N keypoints (issue #40 item 5: FAST "by threshold").

    python experiments/fast_threshold.py SEQ_DIR N [N ...] [--frames 20]

For each target N, prints ``N threshold mean_count``: the threshold in 5, 10, …, 250 whose mean
FAST+ORB keypoint count over the first ``--frames`` frames is closest to N (ties: the lower
threshold). Run on TRAINING sequences only (declared in results/pose_quality_budgets/DECLARED.md).
"""
from __future__ import annotations

import argparse

import numpy as np

from pixer_cv import features
from pixer_cv.data.sequences import load_sequence

THRESHOLDS = tuple(range(5, 255, 5))


def mean_counts(seq_dir: str, frames: int) -> dict:
    seq = load_sequence(seq_dir)
    images = [seq.image(i) for i in range(min(frames, len(seq)))]
    return {t: float(np.mean([len(features.create("FAST", threshold=t).detectAndCompute(im, None)[0])
                              for im in images])) for t in THRESHOLDS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq_dir")
    ap.add_argument("targets", nargs="+", type=int)
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args()
    counts = mean_counts(args.seq_dir, args.frames)
    for n in args.targets:
        t = min(THRESHOLDS, key=lambda t: (abs(counts[t] - n), t))
        print(n, t, f"{counts[t]:.0f}")


if __name__ == "__main__":
    main()
