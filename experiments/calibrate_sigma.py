"""U calibration on held-out training images: the global σ_t that keeps a given image-area fraction.

    OMP_NUM_THREADS=1 python experiments/calibrate_sigma.py ../shared/data/train_images [--keep 0.5,0.7]

For the paper's fixed rule F = (P ≥ 0) ∧ (U ≤ σ_t) to keep a fraction ``keep`` of the pixels of
images like the training photos, σ_t must be the ``keep``-quantile of U over held-out images (the
hash split of :mod:`pixer_cv.data.images`, never trained on). Prints a Markdown table, and the
fraction of a KITTI frame's ORB keypoints that σ_t keeps when ../shared is present.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from pixer_cv import Pixer
from pixer_cv.data.images import ImageFolder


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("train_images")
    ap.add_argument("--keep", default="0.5,0.7,0.85")
    ap.add_argument("--max-images", type=int, default=68)
    args = ap.parse_args()
    pixer = Pixer.from_pretrained()
    held = ImageFolder(args.train_images, split="val")
    us = []
    for i in range(min(len(held), args.max_images)):
        img = held[i]
        us.append(pixer.maps(img)[1].ravel()[::7])
    u = np.concatenate(us)
    kitti = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "kitti_00_first200" / "images"
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(kitti.glob("*.png"))[::20]] if kitti.exists() else []
    maps = [pixer.maps(f)[1] for f in frames]
    orb = cv2.ORB_create(2000)
    kps = [cv2.KeyPoint_convert(orb.detect(f)).reshape(-1, 2) for f in frames]
    print(f"{min(len(held), args.max_images)} held-out images, {u.size} sampled pixels\n")
    print("| keep (held-out area) | σ_t | KITTI area kept | KITTI ORB keypoints kept |")
    print("|---|---|---|---|")
    for keep in [float(k) for k in args.keep.split(",")]:
        sigma = float(np.quantile(u, keep))
        area = np.mean([np.mean(m <= sigma) for m in maps]) if maps else float("nan")
        kp = np.mean([np.mean(m[np.round(p[:, 1]).astype(int).clip(0, m.shape[0] - 1),
                                np.round(p[:, 0]).astype(int).clip(0, m.shape[1] - 1)] <= sigma)
                      for m, p in zip(maps, kps)]) if maps else float("nan")
        print(f"| {keep:.2f} | {sigma:.4f} | {area:.3f} | {kp:.3f} |")


if __name__ == "__main__":
    main()
