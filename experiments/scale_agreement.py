"""Accuracy cost of the inference-resolution knob: agreement of F (and of the keypoints the
keep-ratio policy keeps) at inference_scale s vs full scale, on real frames.

    python experiments/scale_agreement.py [SEQ_DIR] [--frames 20]
"""
from __future__ import annotations

import argparse

import cv2
import numpy as np

import pixer_cv
from pixer_cv.data.sequences import load_sequence
from pixer_cv.policies import KeypointKeepRatio


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("seq", nargs="?", default="sample")
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args()
    seq = load_sequence(args.seq, max_frames=args.frames)
    full = pixer_cv.Pixer.from_pretrained()
    print("| inference_scale | F pixel agreement (σ_t = 0.10) | corr(U) | kept ORB keypoints in common (keypoint-keep 0.5) |")
    print("|---|---|---|---|")
    for s in (0.75, 0.5):
        half = pixer_cv.Pixer(weights=full.net.state_dict(), inference_scale=s)
        agree, corr, common = [], [], []
        for i in range(len(seq)):
            img = seq.image(i)
            f0, f1 = full.featureness(img), half.featureness(img)
            agree.append(float((f0.mask == f1.mask).mean()))
            corr.append(float(np.corrcoef(f0.uncertainty.ravel(), f1.uncertainty.ravel())[0, 1]))
            k0 = pixer_cv.wrap(cv2.ORB_create(2000), model=full, policy=KeypointKeepRatio(0.5)).detect(img)
            k1 = pixer_cv.wrap(cv2.ORB_create(2000), model=half, policy=KeypointKeepRatio(0.5)).detect(img)
            a, b = {k.pt for k in k0}, {k.pt for k in k1}
            common.append(len(a & b) / max(len(a), 1))
        print(f"| {s} | {np.mean(agree):.3f} | {np.mean(corr):.3f} | {np.mean(common):.3f} |")


if __name__ == "__main__":
    main()
