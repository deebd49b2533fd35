"""Where one wrapped ``detectAndCompute`` spends its time (issue #42 item 1).

    python scripts/profile_wrap.py [--detector ORB] [--runs 30] [--repeat 5] [--top 25]

On a 1241×376 frame of the bundled KITTI 00 sample, with the default ``pixer_cv.wrap`` (shipped
model, default policy): first the wall time of each stage called on its own (median over
``--repeat`` medians of ``--runs`` calls each), then a cProfile of the *sequential* wrapped call
(``concurrent=False``: cProfile sees only the calling thread, and in the concurrent call the
network runs in a worker thread). Prints a Markdown table (docs/performance.md) and the
profile's top functions.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time
from typing import Callable, Dict, List

import cv2
import numpy as np


def median_ms(fn: Callable[[], object], runs: int, repeat: int) -> float:
    """Median over ``repeat`` blocks of the median of ``runs`` calls, in ms (after 5 warm calls)."""
    for _ in range(5):
        fn()
    blocks: List[float] = []
    for _ in range(repeat):
        times = []
        for _ in range(runs):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        blocks.append(statistics.median(times))
    return 1e3 * statistics.median(blocks)


def stages(name: str, runs: int, repeat: int) -> tuple:
    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence, sample_path

    img = load_sequence(sample_path()).image(0)
    det = features.create(name)
    wrapped = pixer_cv.wrap(det)
    sequential = pixer_cv.wrap(features.create(name), model=wrapped.pixer, concurrent=False)
    over = wrapped._over
    lever = over.lever()
    model = wrapped.pixer
    cands = over.candidates("detectAndCompute", img, None)
    wrapped.detectAndCompute(img, None)  # last featureness for the selection stage
    out: Dict[str, float] = {}
    out["bare detectAndCompute"] = median_ms(lambda: det.detectAndCompute(img, None), runs, repeat)
    out["over-detecting candidates (twin, + bare count)"] = median_ms(
        lambda: over.candidates("detectAndCompute", img, None), runs, repeat)
    deferred = over.candidates("detectAndCompute", img, None, deferred=True)
    if deferred.describe is not None:  # a pair: the wrapper describes the kept ones only
        out["  the same, descriptors deferred"] = median_ms(
            lambda: over.candidates("detectAndCompute", img, None, deferred=True), runs, repeat)
        kept = np.flatnonzero(wrapped._survivors(deferred, None, img.shape[:2]))
        out["  describe the kept (deferred)"] = median_ms(lambda: deferred.describe(kept), runs, repeat)
    if lever is not None:
        out["  twin detect only"] = median_ms(lambda: lever.twin.detect(img, None), runs, repeat)
    out["twin lookup (OverDetector.lever)"] = median_ms(over.lever, runs, repeat)
    out["preprocessing (grey, pad)"] = median_ms(lambda: model._prepare(img, "image"), runs, repeat)
    batch = model._prepare(img, "image")[None, None]
    out["network (backend run)"] = median_ms(lambda: model._run(batch), runs, repeat)
    out["network + pre/post (wrapper's featureness)"] = median_ms(
        lambda: wrapped._compute_featureness(img), runs, repeat)
    out["selection (_survivors)"] = median_ms(
        lambda: wrapped._survivors(cands, None, img.shape[:2]), runs, repeat)
    out["wrapped, sequential"] = median_ms(lambda: sequential.detectAndCompute(img, None), runs, repeat)
    out["wrapped (default, concurrent)"] = median_ms(lambda: wrapped.detectAndCompute(img, None),
                                                     runs, repeat)
    out["_meta_candidates"] = float(len(cands.keypoints))
    out["_meta_bare"] = float(cands.n_bare)
    return out, sequential, img


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detector", default="ORB", help="a pixer_cv.create name (ORB, FAST, GFTT, SIFT…)")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    from pixer_cv.runtime.cpu import isa_summary

    out, sequential, img = stages(args.detector, args.runs, args.repeat)
    bare = out["bare detectAndCompute"]
    print(f"# {args.detector}, {img.shape[1]}x{img.shape[0]}, {int(out.pop('_meta_candidates'))} "
          f"candidates, bare count {int(out.pop('_meta_bare'))}; {isa_summary()}; "
          f"cv2 threads {cv2.getNumThreads()}")
    print("| stage (called alone) | ms | × bare |\n|---|---:|---:|")
    for k, v in out.items():
        print(f"| {k} | {v:.2f} | {v / bare:.2f} |")
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(args.runs * args.repeat):
        sequential.detectAndCompute(img, None)
    prof.disable()
    buf = io.StringIO()
    stats = pstats.Stats(prof, stream=buf)
    stats.sort_stats("tottime").print_stats(args.top)
    print(buf.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
