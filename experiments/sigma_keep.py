"""Share of ORB-2000 keypoints kept at the paper's thresholds (p_t = 0, sigma_t = 0.10), per
model, on the held-out in-domain frames (.data_mix.val/, made by indomain_finetune.sh) and,
with --kitti00, also on every 10th frame of KITTI 00 (reported, never used for a choice).

    python experiments/sigma_keep.py WEIGHTS_OR_RUN_DIR ... [--kitti00] [--title TEXT]

A run directory stands for its pixer_weights.pt; its name after the first "_" labels the row.
Prints a Markdown table.
"""
from __future__ import annotations

import argparse
import glob
from pathlib import Path


def keep_pct(model, paths) -> float:
    import cv2

    import pixer_cv

    kept = total = 0
    for p in paths:
        f = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        total += len(cv2.ORB_create(2000).detect(f))
        kept += len(pixer_cv.wrap(cv2.ORB_create(2000), model=model, p_t=0.0, sigma_t=0.10).detect(f))
    return 100.0 * kept / max(total, 1)


def main() -> int:
    import pixer_cv

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--kitti00", action="store_true")
    ap.add_argument("--title", default="candidate")
    args = ap.parse_args()
    sets = {"held-out KITTI 06/01 (10 frames)": sorted(glob.glob(".data_mix.val/*.png"))}
    if args.kitti00:
        sets["KITTI 00 frames 0-199 (every 10th; report only)"] = sorted(
            glob.glob("../shared/data/kitti_00_first200/images/*.png"))[::10]
    print(f"| {args.title} | " + " | ".join(f"ORB-2000 kept at p_t = 0, sigma_t = 0.10: {k}" for k in sets) + " |")
    print("|---|" + "---|" * len(sets))
    for arg in args.models:
        path = Path(arg)
        weights = path if path.suffix in (".pt", ".onnx") else path / "pixer_weights.pt"
        name = "shipped" if path.suffix else path.name.split("_", 1)[1]
        model = pixer_cv.Pixer.load(str(weights))
        print(f"| {name} | " + " | ".join(f"{keep_pct(model, p):.1f} %" for p in sets.values()) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
