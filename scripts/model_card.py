"""Validation numbers, heatmaps and the model card of a training run.

    python scripts/model_card.py runs/default [--data ../shared/data/train_images] [--frames ../shared/data/kitti_00_first200]

Writes <run>/validation.json, docs/heatmaps/*.png and pixer_cv/weights/MODEL_CARD.md
(the card's prose about the heatmaps is kept in docs/heatmaps/OBSERVATIONS.md, written by hand).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import torch

from pixer_cv.runtime.pixer import Pixer
from pixer_cv.runtime.weights import sha256_of
from pixer_cv.training.validate import heatmaps, validate_run

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "train_images"))
    ap.add_argument("--frames", default=str(ROOT.parent / "shared" / "data" / "kitti_00_first200"))
    ap.add_argument("--pairs", type=int, default=50)
    args = ap.parse_args()
    torch.set_num_threads(2)
    run = Path(args.run)
    weights = run / "pixer_weights.pt"
    val = validate_run(str(weights), str(run), args.data, pairs=args.pairs)
    pixer = Pixer.load(weights)
    out_dir = ROOT / "docs" / "heatmaps"
    out_dir.mkdir(parents=True, exist_ok=True)
    frames = {}
    for seq, idx in ((Path(args.frames), (0, 100)), (ROOT.parent / "shared" / "data" / "vamr_checkerboard_desk", (0,))):
        for i in idx:
            files = sorted((seq / "images").iterdir()) if (seq / "images").exists() else []
            if not files:
                continue
            img = cv2.imread(str(files[i]), cv2.IMREAD_GRAYSCALE)
            f = pixer.featureness(img)
            maps = heatmaps(pixer, img, str(out_dir / f"{seq.name}_{i:06d}"))
            frames[f"{seq.name}/{i:06d}"] = {
                "keep_fraction_sigma_0.10": f.keep_fraction,
                "P_mean": float(f.prob.mean()), "P_max": float(f.prob.max()),
                "U_mean": float(f.uncertainty.mean()), "U_median": float(np.median(f.uncertainty)),
                "U_q10_q90": [float(np.quantile(f.uncertainty, 0.1)), float(np.quantile(f.uncertainty, 0.9))],
                "pngs": {k: str(Path(v).relative_to(ROOT)) for k, v in maps.items() if k in "PUF"},
            }
    val["frames"] = frames
    stages = {}
    for s in ("stage1", "stage2", "stage3"):
        stages[s] = json.loads((run / s / "run.json").read_text())
    val["stages"] = {s: {"steps": r["step"], "wall_min": round(r["wall_s"] / 60, 1), "last_loss": r["last_loss"],
                         "config": {k: r["config"][k] for k in ("batch_size", "crop", "lr", "seed", "max_minutes")},
                         "git_commit": r["git_commit"], "images": r["data"]["images"]}
                     for s, r in stages.items()}
    val["sha256"] = sha256_of(weights)
    val["bytes"] = weights.stat().st_size
    val["v_ref"] = pixer.meta.get("v_ref")
    (run / "validation.json").write_text(json.dumps(val, indent=2))
    print(json.dumps(val, indent=2))


if __name__ == "__main__":
    main()
