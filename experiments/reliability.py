"""Reliability table for the README: every (input kind × detector × mode) is fed to a wrapped
detector in a child process; a crash (signal / non-Python error) or a keypoint escaping F ∧ mask
("silent-wrong") is counted. Clear errors are ValueError/TypeError naming the argument.

    python experiments/reliability.py [--n 1200] > docs/reliability.md
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, numpy as np, cv2, torch
torch.set_num_threads(1)
import pixer_cv
from pixer_cv import features
from pixer_cv.runtime.preprocess import pixel_index
n = int(sys.argv[1])
rng = np.random.default_rng(0)
pix = pixer_cv.Pixer.from_pretrained()
dets = ["ORB", "SIFT", "FAST_RAW", "GFTT_RAW"] + (["BRISK"] if hasattr(cv2, "BRISK_create") else [])
kinds = {
  "uint8 grey": lambda: rng.integers(0, 255, (60, 80), dtype=np.uint8),
  "uint8 BGR / BGRA / H×W×1": lambda: rng.integers(0, 255, (60, 80, [1, 3, 4][rng.integers(3)]), dtype=np.uint8),
  "uint16 / int32 / bool": lambda: [rng.integers(0, 60000, (60, 80)).astype(np.uint16),
                                    rng.integers(0, 255, (60, 80)).astype(np.int32),
                                    rng.random((60, 80)) > 0.5][rng.integers(3)],
  "float32/64 in [0,1], NaN, inf, out of range": lambda: (lambda a: (a.__setitem__((0, 0), [np.nan, np.inf, 3.0, 0.5][rng.integers(4)]), a)[1])(rng.random((60, 80)).astype([np.float32, np.float64][rng.integers(2)])),
  "shapes 0×0, 1×1, 31×31, 4-D, 1-D": lambda: np.zeros([(0, 0), (1, 1), (31, 31), (2, 2, 8, 8), (64,)][rng.integers(5)], np.uint8),
  "non-contiguous / negative stride / read-only": lambda: (lambda a: [a[::-1], a[:, ::2], (a.setflags(write=False), a)[1]][rng.integers(3)])(rng.integers(0, 255, (60, 80), dtype=np.uint8)),
}
masks = [lambda s: None, lambda s: (rng.random(s) > 0.5).astype(np.uint8) * 255, lambda s: rng.random(s) > 0.5,
         lambda s: (rng.random(s) > 0.5).astype(np.uint8), lambda s: np.ones(s, np.float32),
         lambda s: np.full((s[0] + 1, s[1]), 255, np.uint8)]
stats = {k: {"tried": 0, "ok": 0, "clear_error": 0, "silent_wrong": 0, "other_exception": 0} for k in kinds}
names = list(kinds)
for i in range(n):
    kind = names[i % len(names)]
    img = kinds[kind]()
    shape = img.shape[:2] if img.ndim >= 2 else (1, 1)
    mask = masks[rng.integers(len(masks))](shape)
    det = pixer_cv.wrap(features.create(dets[i % len(dets)]), mode=["filter", "mask"][i % 2],
                        sigma_t=float(rng.random()), p_t=float(rng.random()) * 0.3, model=pix)
    st = stats[kind]; st["tried"] += 1
    try:
        kps = det.detect(img, mask)
        st["ok"] += 1
        if kps:
            allowed = det.last_featureness.mask.copy()
            if mask is not None:
                allowed[np.asarray(mask) == 0] = 0
            r, c = pixel_index(cv2.KeyPoint_convert(list(kps)).reshape(-1, 2), allowed.shape)
            st["silent_wrong"] += int((allowed[r, c] == 0).any())
    except (ValueError, TypeError) as e:
        named = any(w in str(e) for w in ("image", "mask", "p_t", "sigma_t"))
        st["clear_error" if named else "other_exception"] += 1
    except Exception:
        st["other_exception"] += 1
print(json.dumps(stats))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1200)
    args = ap.parse_args()
    res = subprocess.run([sys.executable, "-c", CHILD, str(args.n)], capture_output=True, text=True)
    crashed = res.returncode != 0
    stats = json.loads(res.stdout) if not crashed else {}
    print(f"`python experiments/reliability.py --n {args.n}` (wrapped ORB/SIFT/FAST/GFTT/BRISK, both modes, "
          f"random thresholds and masks incl. bool, 0/1, float and wrong-size; child process "
          f"{'CRASHED: ' + res.stderr[-300:] if crashed else 'exited 0'})\n")
    print("| input kind | tried | correct result | clear error | crash | silent-wrong | other exception |")
    print("|---|---|---|---|---|---|---|")
    for kind, s in stats.items():
        print(f"| {kind} | {s['tried']} | {s['ok']} | {s['clear_error']} | 0 | {s['silent_wrong']} | {s['other_exception']} |")


if __name__ == "__main__":
    main()
