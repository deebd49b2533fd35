"""Accuracy of every inference backend against float32 torch, with the shipped weights.

    python benchmarks/backend_accuracy.py [N_FRAMES] > benchmarks/BACKENDS.md

Per backend, over the first N frames of KITTI 00 (../shared, else the bundled sample): max
|ΔP| and |ΔU|; agreement of F under ``area-keep:0.7``; and the Jaccard overlap of the ORB-2000
keypoints the ``auto`` policy keeps. Also the median time of ``featureness`` at 1241×376.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import cv2
import numpy as np

from pixer_cv import Pixer, policies, wrap
from pixer_cv.policies import apply_policy

BACKENDS = ("torch", "torch-channels-last", "torch-bf16", "onnxruntime", "onnxruntime-int8", "cv2.dnn")


def _frames(n: int):
    root = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "kitti_00_first200" / "images"
    if not root.exists():
        from pixer_cv.data.sequences import sample_path

        root = sample_path() / "images"
    return [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(root.iterdir())[:n]]


def main(n: int = 10) -> str:
    frames = _frames(n)
    ref = Pixer.from_pretrained(backend="torch")
    area = policies.AreaKeep(0.7)
    ref_maps = [apply_policy(area, ref.featureness(f)) for f in frames]
    ref_kept = [{k.pt for k in wrap(cv2.ORB_create(2000), model=ref, concurrent=False).detect(f)} for f in frames]
    lines = [f"Backends vs float32 torch, shipped weights, {len(frames)} KITTI frames (1241×376), "
             f"auto policy = `{policies.AUTO}`", "",
             "| backend | max abs ΔP | max abs ΔU | F agreement (area-keep 0.7) | kept-keypoint Jaccard (auto) | featureness ms (median) |",
             "|---|---|---|---|---|---|"]
    for name in BACKENDS:
        p = ref if name == "torch" else Pixer.from_pretrained(backend=name)
        dp = du = 0.0
        agree, jac, times = [], [], []
        det = wrap(cv2.ORB_create(2000), model=p, concurrent=False)
        for f, r, kept in zip(frames, ref_maps, ref_kept):
            t0 = time.perf_counter()
            m = apply_policy(area, p.featureness(f))
            times.append((time.perf_counter() - t0) * 1e3)
            dp = max(dp, float(np.abs(m.prob - r.prob).max()))
            du = max(du, float(np.abs(m.uncertainty - r.uncertainty).max()))
            agree.append(float(np.mean(m.mask == r.mask)))
            mine = {k.pt for k in det.detect(f)}
            jac.append(len(mine & kept) / max(len(mine | kept), 1))
        lines.append(f"| {name} | {dp:.2e} | {du:.2e} | {np.mean(agree):.4f} | {np.mean(jac):.4f} | "
                     f"{np.median(times[1:] or times):.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(main(int(sys.argv[1]) if len(sys.argv) > 1 else 10))
