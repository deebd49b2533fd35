"""Where one wrapped ``detectAndCompute`` spends its time (issue #42 item 1).

    python scripts/profile_wrap.py [--detector ORB] [--runs 30] [--repeat 5] [--top 25]

On a 1241×376 frame of the bundled KITTI 00 sample, with the default ``pixer_cv.wrap`` (shipped
model, default policy): first the wall time of each stage called on its own (median and min over
``--repeat`` rounds of the median of ``--runs`` calls; the stages interleaved), then a cProfile of the *sequential* wrapped call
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
from typing import Callable, Dict, List, Tuple

import cv2
import numpy as np


def interleaved_ms(stages: Dict[str, Callable[[], object]], runs: int, repeat: int) -> Dict[str, Tuple[float, float]]:
    """Per stage (median, min) in ms over ``repeat`` rounds; a round times ``runs`` calls of each
    stage in turn (so a load that comes and goes hits every stage alike), after 5 warm calls."""
    for fn in stages.values():
        for _ in range(5):
            fn()
    blocks: Dict[str, List[float]] = {k: [] for k in stages}
    for _ in range(repeat):
        for name, fn in stages.items():
            times = []
            for _ in range(runs):
                t = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t)
            blocks[name].append(statistics.median(times))
    return {k: (1e3 * statistics.median(v), 1e3 * min(v)) for k, v in blocks.items()}


def stages(name: str) -> tuple:
    """The stages of one wrapped ``detectAndCompute`` of ``name`` as callables, the sequential
    wrapper (for the profile), the image and (candidates, bare count)."""
    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence, sample_path

    img = load_sequence(sample_path()).image(0)
    det = features.create(name)
    wrapped = pixer_cv.wrap(det)
    sequential = pixer_cv.wrap(features.create(name), model=wrapped.pixer, concurrent=False)
    spread = pixer_cv.wrap(features.create(name), model=wrapped.pixer,
                           policy="spread:keep=1,pool=1.5,rank=response")
    over, model = wrapped._over, wrapped.pixer
    lever = over.lever()
    cands = over.candidates("detectAndCompute", img, None)
    wrapped.detectAndCompute(img, None)  # the last featureness, for the selection stage
    batch = model._prepare(img, "image")[None, None]
    out: Dict[str, Callable[[], object]] = {
        "bare detectAndCompute": lambda: det.detectAndCompute(img, None),
        "over-detecting candidates, every one described (twin, + bare count)":
            lambda: over.candidates("detectAndCompute", img, None)}
    deferred = over.candidates("detectAndCompute", img, None, deferred=True)
    if deferred.describe is not None:  # a pair: the wrapper describes the kept ones only
        kept = np.flatnonzero(wrapped._survivors(deferred, None, img.shape[:2]))
        out["  the same, descriptors deferred (what the wrapper runs)"] = (
            lambda: over.candidates("detectAndCompute", img, None, deferred=True))
        out["  describe the kept (deferred)"] = lambda: deferred.describe(kept)
    if lever is not None:
        out["  twin detect only (no descriptors)"] = lambda: lever.twin.detect(img, None)
    out.update({
        "twin lookup (OverDetector.lever)": over.lever,
        "preprocessing (grey, pad)": lambda: model._prepare(img, "image"),
        "network (onnxruntime run)": lambda: model._run(batch),
        "network + pre/post (the wrapper's featureness)": lambda: wrapped._compute_featureness(img),
        "selection (_survivors: sample P, U; the grid)": lambda: wrapped._survivors(cands, None, img.shape[:2]),
        "wrapped, concurrent=False": lambda: sequential.detectAndCompute(img, None),
        "wrapped, `spread` control (no network)": lambda: spread.detectAndCompute(img, None),
        "wrapped (default: network in a worker thread)": lambda: wrapped.detectAndCompute(img, None)})
    return out, sequential, img, (len(cands.keypoints), cands.n_bare)


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detector", default="ORB", help="a pixer_cv.create name (ORB, FAST, GFTT, SIFT…)")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    from pixer_cv.runtime.cpu import isa_summary

    fns, sequential, img, (n_cands, n_bare) = stages(args.detector)
    out = interleaved_ms(fns, args.runs, args.repeat)
    bare = out["bare detectAndCompute"][0]
    print(f"# {args.detector}, {img.shape[1]}x{img.shape[0]}, {n_cands} candidates, bare count "
          f"{n_bare}; {isa_summary()}; cv2 threads {cv2.getNumThreads()}; median (min) of "
          f"{args.repeat} rounds × {args.runs} calls")
    print("| stage (called alone) | ms, median (min) | × bare |\n|---|---:|---:|")
    for k, (med, low) in out.items():
        print(f"| {k} | {med:.2f} ({low:.2f}) | {med / bare:.2f} |")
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
