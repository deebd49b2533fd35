"""Sweep threshold policies with the VO table on one sequence and pick the ``auto`` default.

For each detector: the baseline, and for each candidate policy the +PIXER run and the two
equal-count controls (random / response top-k at PIXER's measured keep ratio), each over
``--seeds`` seeds. A policy *wins* for a detector when its median ATE is below all three of
baseline, random and response. The policy with the most wins is chosen (ties: the lower
geometric-mean ATE ratio to the best control). Writes ``sweep.json`` (every run's summary)
and ``sweep.md`` into ``--out``.

    OMP_NUM_THREADS=1 python experiments/sweep_policies.py ../shared/data/kitti_00_first200 \
        --out results/sweep_kitti --jobs 2

The sweep sequence must not be the one the chosen default is reported on.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
import legacy_policies  # the retired policy texts these rounds measured
from typing import Any, Dict, List, Optional

legacy_policies.register()

CANDIDATES = ("keypoint-keep:0.5", "keypoint-keep:0.7", "area-keep:0.7", "budget:1000",
              "fixed:0,0.4559")
"""``fixed:0,0.4559``: the paper's rule with σ_t calibrated on held-out training images to keep
85 % of their area (``experiments/calibrate_sigma.py``); on KITTI it keeps ~60 % of ORB keypoints."""
DETECTORS = ("ORB", "SIFT", "BRISK", "FAST", "GFTT")


def _detector_task(seq_dir: str, det: str, policies: List[str], seeds: int,
                   max_frames: Optional[int]) -> Dict[str, Any]:
    """Baseline, every policy and its two controls for one detector (detection recorded once
    per variant and replayed for the other seeds and the controls)."""
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.frontends import RunOptions
    from pixer_cv.eval.table import default_make_detector, seed_runs

    seq = load_sequence(seq_dir, max_frames=max_frames)

    def runs(make, control=None, recording=None):  # the table's runner (detection replayed)
        res, recording = seed_runs(seq, det, lambda name, pixer: make(), seeds, None, RunOptions(), "sweep",
                                   False, control, recording)
        return [r.summary() for r in res], recording

    base, plain = runs(lambda: default_make_detector(det, False))
    result: Dict[str, Any] = {"baseline": base, "pixer": {}, "controls": {}, "keep": {}}
    kp_base = _median(base, "kp_mean")
    for pol in policies:
        pix, _ = runs(lambda: default_make_detector(det, True, policy=pol))
        keep = min(1.0, _median(pix, "kp_mean") / max(kp_base, 1e-9))
        result["pixer"][pol], result["keep"][pol] = pix, keep
        for kind in ("random", "response", "spread"):
            result["controls"][f"{pol}|{kind}"], _ = runs(None, (kind, keep), plain)
    return result


def _median(runs: List[Dict[str, Any]], key: str) -> float:
    from pixer_cv.eval.report import median_of

    return median_of(runs, key)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seq_dir")
    ap.add_argument("--out", required=True)
    ap.add_argument("--detectors", default=",".join(DETECTORS))
    ap.add_argument("--policies", default=";".join(CANDIDATES), help="policies separated by ;")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    dets = [d for d in args.detectors.split(",") if d]
    pols = [p for p in args.policies.split(";") if p]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from pixer_cv.eval.executor import worker_init

    with ProcessPoolExecutor(args.jobs, initializer=worker_init) as pool:
        futures = {d: pool.submit(_detector_task, args.seq_dir, d, pols, args.seeds, args.max_frames)
                   for d in dets}
        res = {d: f.result() for d, f in futures.items()}
    base = {d: {"runs": res[d]["baseline"]} for d in dets}
    pix = {(d, p): {"runs": res[d]["pixer"][p], "keep_ratio": res[d]["keep"][p]} for d in dets for p in pols}
    ctrls = {(d, p, k): {"runs": res[d]["controls"][f"{p}|{k}"]} for d in dets for p in pols
             for k in ("random", "response", "spread")}

    table, score = [], {}
    for p in pols:
        wins, logs = 0, []
        for d in dets:
            b = _median(base[d]["runs"], "rmse_m")
            x = _median(pix[(d, p)]["runs"], "rmse_m")
            rnd = _median(ctrls[(d, p, "random")]["runs"], "rmse_m")
            rsp = _median(ctrls[(d, p, "response")]["runs"], "rmse_m")
            spr = _median(ctrls[(d, p, "spread")]["runs"], "rmse_m")
            win = x < min(b, rnd, rsp)
            wins += win
            logs.append(math.log(x / min(rnd, rsp)))
            table.append({"policy": p, "detector": d, "baseline": b, "pixer": x, "random": rnd,
                          "response": rsp, "spread": spr, "beats_spread": x < spr,
                          "keep_ratio": pix[(d, p)]["keep_ratio"], "win": win,
                          "rpe_rot": {k: _median(v, "rpe_rot_deg") for k, v in (
                              ("baseline", base[d]["runs"]), ("pixer", pix[(d, p)]["runs"]),
                              ("random", ctrls[(d, p, "random")]["runs"]),
                              ("response", ctrls[(d, p, "response")]["runs"]),
                              ("spread", ctrls[(d, p, "spread")]["runs"]))}})
        score[p] = (wins, -math.exp(statistics.mean(logs)))
    chosen = max(pols, key=lambda p: score[p])
    result = {"sequence": args.seq_dir, "seeds": args.seeds, "detectors": dets, "policies": pols,
              "chosen": chosen, "score": {p: [s[0], -s[1]] for p, s in score.items()}, "table": table,
              "raw": {"baseline": base, "pixer": {f"{d}|{p}": v for (d, p), v in pix.items()},
                      "controls": {"|".join(k): v for k, v in ctrls.items()}}}
    (out / "sweep.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [f"Sweep on `{args.seq_dir}` (median ATE m over {args.seeds} seeds; **bold** = PIXER "
             "below baseline and both equal-count controls)", "",
             "| policy | detector | keep | baseline | PIXER | random | response | spread | RPE rot PIXER / base / spread |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in table:
        px = f"**{row['pixer']:.3f}**" if row["win"] else f"{row['pixer']:.3f}"
        lines.append(f"| {row['policy']} | {row['detector']} | {row['keep_ratio']:.2f} | {row['baseline']:.3f} | "
                     f"{px} | {row['random']:.3f} | {row['response']:.3f} | {row['spread']:.3f} | "
                     f"{row['rpe_rot']['pixer']:.3f} / {row['rpe_rot']['baseline']:.3f} / "
                     f"{row['rpe_rot']['spread']:.3f} |")
    lines += ["", "| policy | wins (of %d) | geo-mean ATE / best of random, response | below spread control |" % len(dets),
              "|---|---|---|---|"]
    lines += [f"| {p} | {score[p][0]} | {-score[p][1]:.3f} | "
              f"{sum(r['beats_spread'] for r in table if r['policy'] == p)} |" for p in pols]
    lines += ["", f"Chosen: `{chosen}`"]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
