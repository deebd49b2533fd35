"""Checkerboard-desk only: match correctness and PIXER score on vs off the checkerboard.

The board's outline (the 9 × 6 inner-corner grid, 0.04 m squares, plus one square of margin)
is projected into each frame with the ground-truth pose; every ratio-test match of the
current frame is classed on / off the board, and scored against the GT epipolar geometry
(:mod:`pixer_cv.eval.match_quality`).

    OMP_NUM_THREADS=1 python experiments/desk_board_matches.py ../shared/data/vamr_checkerboard_desk
"""
from __future__ import annotations

import argparse
from typing import List, Optional

import cv2
import numpy as np

BOARD = np.array([[-0.04, -0.04, 0.0], [0.36, -0.04, 0.0], [0.36, 0.24, 0.0], [-0.04, 0.24, 0.0]])


def board_outline(T_wc: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(4, 2) float32 pixel outline of the board in a frame with camera-to-world pose T_wc."""
    T_cw = np.linalg.inv(T_wc)
    Xc = BOARD @ T_cw[:3, :3].T + T_cw[:3, 3]
    uv = Xc @ K.T
    return (uv[:, :2] / uv[:, 2:3]).astype(np.float32)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq_dir")
    from pixer_cv.features import HANDCRAFTED

    ap.add_argument("--detectors", default=",".join(HANDCRAFTED))
    ap.add_argument("--min-baseline", type=float, default=0.02)
    ap.add_argument("--stride", type=int, default=4)
    args = ap.parse_args(argv)
    from pixer_cv import Pixer, features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.match_quality import detect_scored, gt_fundamental, pairs_by_baseline, sampson_px
    from pixer_cv.eval.matching import ratio_test_match
    from pixer_cv.policies import featureness_score

    seq = load_sequence(args.seq_dir)
    pixer = Pixer.from_pretrained()
    pairs = pairs_by_baseline(seq.centres, args.min_baseline, stride=args.stride)
    print(f"{len(pairs)} pairs; per detector: share of matches on the board, precision "
          "(Sampson < 1 px) and mean S = P(1-U) on / off the board\n")
    print("| detector | matches on board | precision on / off | mean S on / off |\n|---|---|---|---|")
    for name in [d for d in args.detectors.split(",") if d]:
        det = features.create(name)
        matcher = cv2.BFMatcher(int(det.defaultNorm()))
        rows = []
        for i, j in pairs:
            ref, cur = (detect_scored(det, pixer, seq.image(k)) for k in (i, j))
            q, t = ratio_test_match(matcher, cur.descriptors, ref.descriptors, 0.8)
            if not len(q):
                continue
            p_cur = cur.points[q]
            F = gt_fundamental(seq.poses[i], seq.poses[j], seq.K)
            ok = sampson_px(F, ref.points[t], p_cur) < 1.0
            outline = board_outline(seq.poses[j], seq.K)
            on = np.array([cv2.pointPolygonTest(outline, (float(x), float(y)), False) >= 0
                           for x, y in p_cur])
            rows.append(np.c_[ok, on, featureness_score(cur.prob, cur.unc)[q]])
        r = np.vstack(rows)
        on = r[:, 1] > 0
        print(f"| {name} | {on.mean():.2f} | {r[on, 0].mean():.3f} / {r[~on, 0].mean():.3f} | "
              f"{r[on, 2].mean():.3f} / {r[~on, 2].mean():.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
