"""Issue #46: the measured cost of every budget-comparison selection, for the rule's "overlapping
intervals → the cheaper" (pixer_cv.eval.budget_rule.choose).

    python experiments/selection_cost.py [--frames 20] [--reps 3] [--out results/pose_quality_budgets/cost.json]

ms a frame of ``pixer_cv.wrap(cv2.ORB_create(2000), policy=P).detectAndCompute`` on the first
``--frames`` frames of KITTI 06 (a training sequence), for each selection as a policy, the
policies interleaved frame by frame (so load and clock drift hit them alike), median over frames
of the best of ``--reps`` calls. The bare ORB is timed the same way. A ratio within one run; the
absolute numbers depend on the machine and its load (written beside them).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SELECTIONS = {
    "pixer": "pixer",
    "S-ssc": "spread:keep=1,pool=1.5,layout=ssc",
    "S-quadtree": "spread:keep=1,pool=1.5,layout=quadtree",
    "S-autogrid": "spread:keep=1,pool=1.5,cell=auto",
    "autogrid": "spread:keep=1,pool=1.5,rank=response,cell=auto",
    "autogrid32": "spread:keep=1,pool=1.5,rank=response,cell=auto,min_cell=32",
    "spread": "spread:keep=1,pool=1.5,rank=response",
    "ssc": "spread:keep=1,pool=1.5,rank=response,layout=ssc",
    "quadtree": "spread:keep=1,pool=1.5,rank=response,layout=quadtree",
}
"""Each selection of the comparison as the policy ``wrap`` would run it (the controls draw from
the same 1.5 × candidates there)."""


def main(argv: Optional[List[str]] = None) -> int:
    import cv2
    import numpy as np

    import pixer_cv
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.runtime.cpu import isa_summary

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seq", default=str(ROOT.parent / "shared" / "data" / "kitti_06_first51"))
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "results" / "pose_quality_budgets" / "cost.json"))
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    seq = load_sequence(args.seq)
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in seq.image_paths[: args.frames]]
    dets = {"bare": cv2.ORB_create(2000)}
    dets.update({name: pixer_cv.wrap(cv2.ORB_create(2000), policy=pol) for name, pol in SELECTIONS.items()})
    for d in dets.values():  # warm-up: sessions built, twins made
        d.detectAndCompute(images[0], None)
    ms: Dict[str, List[float]] = {name: [] for name in dets}
    for img in images:
        for name, d in dets.items():
            best = float("inf")
            for _ in range(args.reps):
                t0 = time.perf_counter()
                d.detectAndCompute(img, None)
                best = min(best, time.perf_counter() - t0)
            ms[name].append(1000.0 * best)
    med = {name: float(np.median(v)) for name, v in ms.items()}
    out = {"command": "python experiments/selection_cost.py " + " ".join(argv or sys.argv[1:]),
           "sequence": seq.name, "frames": len(images), "reps": args.reps,
           "cpu": platform.processor() or platform.machine(), "isa": isa_summary(),
           "loadavg": list(os.getloadavg()), "ms_per_frame_median": med,
           "ratio_to_bare": {k: v / med["bare"] for k, v in med.items()}}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    for name, v in sorted(med.items(), key=lambda kv: kv[1]):
        print(f"{name:12s} {v:7.2f} ms  ({v / med['bare']:.2f} × bare)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
