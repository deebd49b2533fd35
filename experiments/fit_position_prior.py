"""Fit the position-prior control (issue #22, item 5) on utility labels of training sequences.

    .venv/bin/python experiments/fit_position_prior.py --out results/position_prior/kitti.json \
        ../shared/data/kitti_06_first51:0.5 ../shared/data/kitti_01_first51:0.5

Each argument is SEQ_DIR:MIN_BASELINE (the label's partner frame, metres). Labels of ORB, SIFT,
BRISK, FAST and GFTT (detector-agnostic prior) are computed once and cached under
``--cache`` (pixer_cv.data.utility_labels); the prior is a 16 × 8 table of the share of correct
matches per cell of (x/W, y/H). Use it with ``pixer-cv match-quality ... --position-prior FILE``.
Evaluation sequences are refused by the label module.
"""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequences", nargs="+", help="SEQ_DIR:MIN_BASELINE")
    ap.add_argument("--out", required=True)
    ap.add_argument("--cache", default="runs/labels")
    ap.add_argument("--detectors", default="ORB,SIFT,BRISK,FAST,GFTT")
    ap.add_argument("--stride", type=int, default=1)
    args = ap.parse_args(argv)
    from pathlib import Path

    from pixer_cv.data.utility_labels import LabelConfig, labels_cached
    from pixer_cv.eval.position_prior import PositionPrior
    from pixer_cv.features import available

    frames = []
    for item in args.sequences:
        seq_dir, _, b = item.rpartition(":")
        if not seq_dir:
            raise SystemExit(f"give SEQ_DIR:MIN_BASELINE, got {item!r}")
        for det in args.detectors.split(","):
            if det.upper() not in available():
                raise SystemExit(f"unknown detector {det!r}")
            if det.upper() == "BRISK":
                try:
                    import cv2

                    cv2.BRISK_create
                except AttributeError:
                    continue
            frames += labels_cached(seq_dir, det, args.cache,
                                    LabelConfig(min_baselines=(float(b),), stride=args.stride))
    prior = PositionPrior.fit(frames)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    prior.save(args.out)
    print(f"fitted on {sum(len(f.points) for f in frames)} keypoints of {len(frames)} frames; "
          f"prior range {prior.table.min():.3f}–{prior.table.max():.3f} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
