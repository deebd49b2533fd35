"""Label AUC of the position-only prior on the utility head's held-out frames (issue #27): what
the head must beat knowing only *where* a keypoint is.

    .venv/bin/python experiments/utility_position_auc.py [--cache runs/labels]

Same labels and split as ``experiments/train_utility_head.py`` (last 20 % of each sequence's
labelled frames held out); the prior (16 × 8 cells) is fit on the held-in frames of all
sequences together, as the head is.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="runs/labels")
    ap.add_argument("--pool", type=float, default=1.5)
    args = ap.parse_args(argv)
    import cv2
    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from utility_labels_build import TRAINING

    from pixer_cv.data.utility_labels import FrameLabels, LabelConfig, labels_cached
    from pixer_cv.eval.position_prior import PositionPrior
    from pixer_cv.training.utility import auc, frame_target

    held_in, held_out = [], {}
    for seq_dir, baselines, stride in TRAINING:
        frames = []
        for det in ("ORB", "SIFT", "BRISK", "FAST", "GFTT"):
            if det == "BRISK" and not hasattr(cv2, "BRISK_create"):
                continue
            frames += labels_cached(seq_dir, det, args.cache,
                                    LabelConfig(min_baselines=baselines, stride=stride), pool=args.pool)
        ids = sorted({f.frame for f in frames})
        cut = ids[int(round(len(ids) * 0.8))]
        merged = []
        for f in frames:  # one label column: the mean over offsets, thresholded at ½ for the fit
            t, has = frame_target(f.labels)
            merged.append((f, t, has))
        held_in += [FrameLabels(f.frame, f.points[has], f.responses[has], f.sizes[has], f.octaves[has],
                                (t >= 0.5).astype(np.int8)[:, None], f.partners[:1], f.shape)
                    for f, t, has in merged if f.frame < cut]
        held_out[seq_dir.rsplit("/", 1)[-1]] = [(f, t, has) for f, t, has in merged if f.frame >= cut]
    prior = PositionPrior.fit(held_in)
    allv, allt = [], []
    for name, items in held_out.items():
        s = np.concatenate([prior.score(f.points[has], f.shape) for f, t, has in items])
        t = np.concatenate([t for _, t, _ in items])
        allv.append(s)
        allt.append(t)
        print(f"held-out {name}: position-prior AUC {auc(s, t):.4f} ({len(t)} keypoints)")
    print(f"held-out all: position-prior AUC {auc(np.concatenate(allv), np.concatenate(allt)):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
