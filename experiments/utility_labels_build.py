"""Build (and cache) the utility labels the utility head trains on (issue #27).

    .venv/bin/python experiments/utility_labels_build.py [--cache runs/labels]

Training sequences only (the label module refuses the evaluation ones): KITTI 06 and 01 frames
0–50 (partners ≥ 0.5 m and ≥ 1.5 m away), 7-Scenes RedKitchen every 5th frame (≥ 2 cm and
≥ 5 cm). Keypoints are the over-detected candidates (pool 1.5) of ORB, SIFT, BRISK, FAST, GFTT
— what the count-preserving default chooses from.
"""
from __future__ import annotations

import argparse
import sys
import time

TRAINING = (
    ("../shared/data/kitti_06_first51", (0.5, 1.5), 1),
    ("../shared/data/kitti_01_first51", (0.5, 1.5), 1),
    ("../shared/data/7scenes_redkitchen_1000", (0.02, 0.05), 5),
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="runs/labels")
    ap.add_argument("--detectors", default="ORB,SIFT,BRISK,FAST,GFTT")
    ap.add_argument("--pool", type=float, default=1.5)
    args = ap.parse_args(argv)
    import cv2
    import numpy as np

    from pixer_cv.data.utility_labels import LabelConfig, labels_cached

    for seq_dir, baselines, stride in TRAINING:
        for det in args.detectors.split(","):
            if det == "BRISK" and not hasattr(cv2, "BRISK_create"):
                continue
            t0 = time.time()
            frames = labels_cached(seq_dir, det, args.cache,
                                   LabelConfig(min_baselines=baselines, stride=stride), pool=args.pool)
            lab = np.concatenate([f.labels for f in frames]) if frames else np.zeros((0, 2))
            valid = lab >= 0
            print(f"{seq_dir.rsplit('/', 1)[-1]:28s} {det:6s} frames {len(frames):4d} keypoints "
                  f"{len(lab):7d} positive {np.mean(lab[valid] == 1):.3f} ({time.time() - t0:.0f} s)",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
