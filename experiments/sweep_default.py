"""Choose the default policy of ``wrap()`` by a pre-declared rule (drop-in-safety issue).

Question: which policy removes what PIXER rates least useful without hurting VO code that was
tuned to its detector — with the descriptor-matching *and* the KLT-tracking front-end?

Candidates (``ROUNDS``, each fixed before its run). Round 1: today's ``budget:1000`` (the old ``auto``: a cap, listed
for comparison; it cannot be the default, which must impose no cap), and pure vetoes that drop
the lowest-S fraction of each frame's keypoints and keep the detector's order:
``veto:0.2``, ``veto:0.3``, ``veto:0.5``, and ``veto:0.3,uncertainty`` (drop the highest U).

Rows: ORB, SIFT, BRISK, FAST, GFTT with the matching front-end; FAST, GFTT with KLT
(re-detect below 1500 tracks). Seeds 0–4 (KLT: start frames 0, 3, 6, 9, 12), USAC, on the
tuning sequence ``kitti_00_first200`` only.

Pre-declared rule:
  1. eligible = no cap, and on every row median ATE ≤ 1.10 × bare and median RPE rotation
     ≤ 1.05 × bare, and no seed with ATE > 3 × that seed's bare ATE, and ≥ 20 % of each
     detector's keypoints dropped;
  2. among the eligible: most matching rows with median RPE rotation below bare; ties: the
     lowest geometric mean of RPE-rotation ratios (pixer / bare) over all 7 rows; then the
     smaller drop;
  3. if none is eligible: fewest violated rows, then as in 2 (and the choice is reported as
     not meeting the bar).

    OMP_NUM_THREADS=1 .venv/bin/python experiments/sweep_default.py \\
        ../shared/data/kitti_00_first200 --out results/sweep_default_kitti --jobs 2

Writes ``sweep.json`` (every run's summary) and ``sweep.md`` (per-candidate table, the verdict)
into ``--out``. Never run it on an evaluation sequence you report the default on.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
import legacy_policies  # the retired policy texts these rounds measured
from _sweep import candidate_runs, med as _med
from typing import Any, Dict, List, Tuple

legacy_policies.register()

ROUNDS = {
    1: ("budget:1000", "veto:0.2", "veto:0.3", "veto:0.5", "veto:0.3,uncertainty"),
    # round 2, declared after round 1 showed that the global vetoes hurt the clustered
    # detectors (FAST, GFTT, BRISK) and the only candidate without a violation was the capped
    # grid: the same rule over vetoes that keep (or even out) the spatial distribution
    2: ("spread-keep:0.8", "spread-keep:0.7", "spread-keep:0.5", "cell-veto:0.3", "cell-veto:0.5"),
    # round 3 is exploratory, run after the default was set from round 2 (it did not change
    # it): PIXER as a veto in front of the detector's own grid ranking, the one selection that
    # matched the `spread` control on KITTI in the match-quality measurements
    3: ("veto-spread:0.5,0.2", "veto-spread:0.7,0.2", "veto-spread:0.5,0.3"),
}
CANDIDATES = ROUNDS[1]
CAPPED = {"budget:1000"}
ROWS = (("matching", "ORB"), ("matching", "SIFT"), ("matching", "BRISK"), ("matching", "FAST"),
        ("matching", "GFTT"), ("klt", "FAST"), ("klt", "GFTT"))


def _block(seq_dir: str, frontend: str, det: str, seeds: int, estimator: str,
           candidates: Tuple[str, ...]) -> Dict[str, Any]:
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.frontends import RunOptions
    from pixer_cv.eval.core import VOConfig

    return candidate_runs(load_sequence(seq_dir), det, RunOptions(frontend, VOConfig(estimator=estimator)),
                          seeds, candidates)


def evaluate(blocks: Dict[Tuple[str, str], Dict[str, Any]],
             candidates: Tuple[str, ...] = CANDIDATES) -> Tuple[List[Dict[str, Any]], str]:
    """Per-candidate verdicts under the module's rule; returns (rows, chosen policy)."""
    verdicts = []
    for pol in candidates:
        violations, below, ratios, drops, breaks = [], 0, [], [], 0
        for (fe, det), b in blocks.items():
            base, pix = b["baseline"], b["pixer"][pol]
            ate_r = _med(pix, "rmse_m") / _med(base, "rmse_m")
            rot_r = _med(pix, "rpe_rot_deg") / _med(base, "rpe_rot_deg")
            drop = 1.0 - _med(pix, "kp_mean") / _med(base, "kp_mean")
            broke = sum(p["rmse_m"] > 3 * q["rmse_m"] for p, q in zip(pix, base))
            breaks += broke
            ratios.append(rot_r)
            drops.append(drop)
            if ate_r > 1.10 or rot_r > 1.05 or broke or drop < 0.20:
                violations.append(f"{fe}/{det}")
            if fe == "matching" and rot_r < 1.0:
                below += 1
        geo = math.exp(sum(math.log(r) for r in ratios) / len(ratios))
        verdicts.append({"policy": pol, "eligible": not violations and pol not in CAPPED,
                         "violations": violations, "matching_rpe_below_bare": below,
                         "geo_rpe_ratio": geo, "broken_seeds": breaks,
                         "min_drop": min(drops), "mean_drop": statistics.mean(drops)})
    pool = [v for v in verdicts if v["eligible"]] or [v for v in verdicts if v["policy"] not in CAPPED]
    key = lambda v: (len(v["violations"]), -v["matching_rpe_below_bare"], v["geo_rpe_ratio"],  # noqa: E731
                     v["mean_drop"])
    return verdicts, min(pool, key=key)["policy"]


def write_md(blocks, verdicts, chosen, path: Path, meta: Dict[str, Any],
             candidates: Tuple[str, ...] = CANDIDATES) -> None:
    lines = [f"# Default-policy sweep on {meta['sequence']} (tuned here)", "",
             f"Command: `{meta['command']}` — {meta['wall_s']:.0f} s, {meta['seeds']} seeds, "
             f"estimator {meta['estimator']}. Rule: experiments/sweep_default.py docstring.", "",
             "| policy | eligible | rows violating | matching rows RPE rot < bare | geo-mean RPE rot ratio | broken seeds | min drop % |",
             "|---|---|---|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| `{v['policy']}` | {'yes' if v['eligible'] else 'no'} | "
                     f"{', '.join(v['violations']) or '—'} | {v['matching_rpe_below_bare']} of 5 | "
                     f"{v['geo_rpe_ratio']:.3f} | {v['broken_seeds']} | {100 * v['min_drop']:.1f} |")
    lines += ["", f"**Chosen: `{chosen}`**", "",
              "Per row (medians over seeds; ratio = pixer / bare):", "",
              "| front-end | detector | policy | ATE m | ATE ratio | RPE rot deg | RPE ratio | KP | drop % |",
              "|---|---|---|---|---|---|---|---|---|"]
    for (fe, det), b in blocks.items():
        base = b["baseline"]
        lines.append(f"| {fe} | {det} | bare | {_med(base, 'rmse_m'):.3f} | 1 | "
                     f"{_med(base, 'rpe_rot_deg'):.4f} | 1 | {_med(base, 'kp_mean'):.0f} | 0 |")
        for pol in candidates:
            pix = b["pixer"][pol]
            lines.append(
                f"| {fe} | {det} | `{pol}` | {_med(pix, 'rmse_m'):.3f} | "
                f"{_med(pix, 'rmse_m') / _med(base, 'rmse_m'):.3f} | {_med(pix, 'rpe_rot_deg'):.4f} | "
                f"{_med(pix, 'rpe_rot_deg') / _med(base, 'rpe_rot_deg'):.3f} | {_med(pix, 'kp_mean'):.0f} | "
                f"{100 * (1 - _med(pix, 'kp_mean') / _med(base, 'kp_mean')):.1f} |")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("seq_dir")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--estimator", default="usac", choices=["ransac", "usac"])
    ap.add_argument("--round", type=int, default=1, choices=sorted(ROUNDS),
                    help="candidate set (see ROUNDS)")
    args = ap.parse_args()
    if "kitti_00" not in args.seq_dir and "vamr" in args.seq_dir:
        raise SystemExit("the default is chosen on KITTI and reported on the desk sequence")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from pixer_cv.eval.executor import worker_init

    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn"), initializer=worker_init) as pool:
        cands = ROUNDS[args.round]
        futs = {row: pool.submit(_block, args.seq_dir, row[0], row[1], args.seeds, args.estimator, cands)
                for row in sorted(ROWS, key=lambda r: r[1] not in ("BRISK", "SIFT"))}
        blocks = {row: futs[row].result() for row in ROWS}
    wall = time.perf_counter() - t0
    verdicts, chosen = evaluate(blocks, cands)
    meta = {"sequence": Path(args.seq_dir).name, "seeds": args.seeds, "estimator": args.estimator,
            "wall_s": wall, "command": "python experiments/sweep_default.py " + args.seq_dir
            + f" --out {args.out} --seeds {args.seeds} --jobs {args.jobs} --estimator {args.estimator}"
            + f" --round {args.round}", "round": args.round, "candidates": list(cands)}
    (out / "sweep.json").write_text(json.dumps(
        {"meta": meta, "verdicts": verdicts, "chosen": chosen,
         "blocks": {f"{fe}/{det}": b for (fe, det), b in blocks.items()}}, indent=1) + "\n")
    write_md(blocks, verdicts, chosen, out / "sweep.md", meta, cands)
    print((out / "sweep.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
