"""Ground-truth match correctness of keypoint selections, per detector (no RANSAC, no drift).

For each detector and frame pair (GT baseline ≥ ``--min-baseline``), every selection of
:data:`pixer_cv.eval.match_quality.SELECTIONS` keeps the same number of keypoints per frame;
their ratio-test matches are scored against the ground-truth epipolar geometry (Sampson
distance < ``--threshold`` px). Writes ``match_quality.json`` and ``match_quality.md``.

    OMP_NUM_THREADS=1 python scripts/match_quality.py ../shared/data/kitti_00_first200 \
        --min-baseline 0.5 --out results/match_quality_kitti
    OMP_NUM_THREADS=1 python scripts/match_quality.py ../shared/data/vamr_checkerboard_desk \
        --min-baseline 0.02 --stride 2 --out results/match_quality_desk
"""
from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Optional

DETECTORS = ("ORB", "SIFT", "BRISK", "FAST", "GFTT")


def _task(seq_dir: str, det: str, policy: str, keep: float, min_baseline: float, stride: int,
          threshold: float) -> Dict[str, Any]:
    from pixer_cv import Pixer, features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.match_quality import evaluate_selections, pairs_by_baseline
    from pixer_cv.policies import parse_policy

    seq = load_sequence(seq_dir)
    pairs = pairs_by_baseline(seq.centres, min_baseline, stride=stride)
    return evaluate_selections(seq, features.create(det), Pixer.from_pretrained(),
                               parse_policy(policy), pairs, keep=keep, threshold_px=threshold)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq_dir")
    ap.add_argument("--out", required=True)
    ap.add_argument("--detectors", default=",".join(DETECTORS))
    ap.add_argument("--policy", default="auto")
    ap.add_argument("--keep", type=float, default=0.7,
                    help="fraction kept where the policy keeps everything")
    ap.add_argument("--min-baseline", type=float, required=True, help="GT units (m)")
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--threshold", type=float, default=1.0, help="Sampson px")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    dets = [d for d in args.detectors.split(",") if d]
    from pixer_cv import features
    from pixer_cv.policies import parse_policy

    try:
        policy = parse_policy(args.policy)
        unknown = [d for d in dets if d.upper() not in features.available()]
        if unknown:
            raise ValueError(f"unknown feature type(s) {unknown}; available: {', '.join(features.available())}")
    except (KeyError, ValueError) as exc:
        ap.error(str(exc))
    if not policy.selects():
        ap.error(f"--policy {args.policy!r} works on image areas; give a keypoint-level policy "
                 "(budget, keypoint-keep, spread-keep, auto)")
    if not 0.0 < args.keep <= 1.0 or args.min_baseline <= 0 or args.stride < 1 or args.threshold <= 0:
        ap.error("need 0 < --keep <= 1, --min-baseline > 0, --stride >= 1, --threshold > 0")
    if not Path(args.seq_dir).exists():
        ap.error(f"sequence not found: {args.seq_dir}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from pixer_cv.eval.match_quality import SELECTIONS
    from pixer_cv.eval.table import worker_init

    with ProcessPoolExecutor(args.jobs, initializer=worker_init) as pool:
        futures = {d: pool.submit(_task, args.seq_dir, d, args.policy, args.keep,
                                  args.min_baseline, args.stride, args.threshold) for d in dets}
        res = {d: f.result() for d, f in futures.items()}
    meta = {k: getattr(args, k) for k in ("seq_dir", "policy", "keep", "min_baseline", "stride", "threshold")}
    (out / "match_quality.json").write_text(json.dumps({"meta": meta, "results": res}, indent=1) + "\n")
    lines = [f"Match correctness on `{args.seq_dir}`: policy `{args.policy}` (keep {args.keep} where it "
             f"keeps all), pairs with GT baseline ≥ {args.min_baseline}, stride {args.stride}, "
             f"Sampson < {args.threshold} px. Per pair: keypoints per frame, ratio-test matches, "
             "correct matches, precision, 64-px cells holding a correct match.", "",
             "| detector | selection | KP/frame | matches | correct | precision | cells |",
             "|---|---|---|---|---|---|---|"]
    for d in dets:
        for name in SELECTIONS:
            r = res[d][name]
            lines.append(f"| {d} | {name} | {r['kp_per_frame']:.0f} | {r['matches_per_pair']:.1f} | "
                         f"{r['correct_per_pair']:.1f} | {r['precision']:.3f} | {r['cells_per_pair']:.1f} |")
    lines.append(f"\npairs: {res[dets[0]]['all']['pairs']}")
    from pixer_cv.eval.match_quality import RANK_KEYS

    lines += ["", "Precision of all ratio-test matches by quintile of the current keypoint's "
              "within-frame rank (Q1 = lowest S / P / U / response):", "",
              "| detector | ranked by | Q1 | Q2 | Q3 | Q4 | Q5 |", "|---|---|---|---|---|---|---|"]
    for d in dets:
        for key in RANK_KEYS:
            lines.append(f"| {d} | {key} | " + " | ".join(f"{v:.3f}" for v in res[d]["by_rank"][key]) + " |")
    (out / "match_quality.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
