"""Does ordering correspondences by PIXER featureness help the pose estimator (PROSAC)?

    OMP_NUM_THREADS=1 python experiments/prosac_order.py ../shared/data/kitti_00_first200 --out results/prosac_kitti

For each detector, wrapped with PIXER's ``auto`` policy (detection recorded once, replayed), VO is
run with: cv2.RANSAC (the table's estimator); USAC with uniform sampling; USAC-PROSAC with the
correspondences sorted by descriptor ratio (the classic PROSAC order); USAC-PROSAC sorted by
PIXER featureness min(S_cur, S_ref). ``usac`` vs ``prosac`` isolates the effect of the order.
Median over seeds; writes ``prosac.md`` and ``prosac.json``.
"""
from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

CONFIGS = (("ransac", "none"), ("usac", "none"), ("prosac", "distance"), ("prosac", "featureness"))


def _task(seq_dir: str, det: str, seeds: int, max_frames):
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.replay import record_or_replay
    from pixer_cv.eval.table import default_make_detector
    from pixer_cv.eval.vo import run_vo

    seq = load_sequence(seq_dir, max_frames=max_frames)
    rec = None
    out = {}
    for est, order in CONFIGS:
        runs = []
        for s in range(seeds):
            d, rec = record_or_replay(lambda: default_make_detector(det, True), rec)
            runs.append(run_vo(seq, d, seed=s, estimator=est, order=order).summary())
        out[f"{est}/{order}"] = runs
    return det, out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("seq_dir")
    ap.add_argument("--out", required=True)
    from pixer_cv.features import HANDCRAFTED

    ap.add_argument("--detectors", default=",".join(HANDCRAFTED))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    dets = [d for d in args.detectors.split(",") if d]
    from pixer_cv.eval.executor import worker_init

    with ProcessPoolExecutor(args.jobs, initializer=worker_init) as pool:
        res = dict(f.result() for f in [pool.submit(_task, args.seq_dir, d, args.seeds, args.max_frames)
                                        for d in dets])
    from pixer_cv.eval.report import median_of as med
    lines = [f"`{args.seq_dir}`, PIXER auto policy, median over {args.seeds} seeds: ATE m / RPE rot deg", "",
             "| detector | " + " | ".join(f"{e} / {o}" for e, o in CONFIGS) + " |",
             "|---|" + "---|" * len(CONFIGS)]
    for d in dets:
        cells = [f"{med(res[d][f'{e}/{o}'], 'rmse_m'):.3f} / {med(res[d][f'{e}/{o}'], 'rpe_rot_deg'):.3f}"
                 for e, o in CONFIGS]
        lines.append(f"| {d} | " + " | ".join(cells) + " |")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "prosac.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "prosac.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
