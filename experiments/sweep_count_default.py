"""Choose the count-preserving default of ``wrap()`` by a pre-declared rule (drop-in issue #21).

Question: which selection returns the count the client configured (or which fewer-keypoints
mode) without hurting VO code that was tuned to its detector — matching, KLT, and the two
client configurations — on a driving and an indoor *training/tuning* sequence?

Candidates (``CANDIDATES``, fixed before the run):
  (a) count-preserving, over-detect by ``pool`` and return the bare count:
      ``spread:keep=1,pool=1.5`` and ``spread:keep=1,pool=2`` (rank by S over the 32-px grid),
      ``spread:keep=1,pool=2,rank=response,veto=0.25`` (PIXER vetoes the lowest-S quarter of
      the candidates, the detector's response ranks the rest over the grid);
  (b) halving with a floor: ``spread:keep=0.5,pool=1,floor=1000``;
  (c) halving (the previous default): ``spread:keep=0.5,pool=1``.

Rows (per sequence): ORB, SIFT, BRISK, FAST, GFTT with the matching front-end; FAST, GFTT and
the client's FAST25 (threshold 25 + NMS) with KLT (re-detect replaces the tracks below 1500,
no forward–backward check); the client's ORB_FT2 (1000 features, FAST threshold 2) with the
cross-check matcher keeping the 300 best matches. Seeds 0–4 (KLT: start frames 0, 3, …), USAC.
Sequences: ``kitti_00_first200`` (every frame) and ``7scenes_redkitchen_1000`` (every
``--indoor-step``-th frame, the keyframe rule chosen on it by ``experiments/keyframe_step.py``).
The checkerboard desk is held out (reported with the chosen default, never swept).

Pre-declared rule:
  1. eligible = on every row of both sequences: median ATE ≤ 1.10 × bare, median RPE rotation
     ≤ 1.05 × bare, no seed with ATE > 3 × that seed's bare ATE, the cross-check row never
     short of 300 matches on more frames than bare, and mean keypoints per frame within ±5 %
     of bare (the count contract; (b) and (c) are measured for comparison and fail it);
  2. among the eligible: most matching rows (of 10) with median RPE rotation below bare; ties:
     the lowest geometric mean of RPE-rotation ratios over all 18 rows;
  3. if none is eligible: fewest violated rows, then as in 2 (reported as not meeting the bar).

    OMP_NUM_THREADS=1 .venv/bin/python experiments/sweep_count_default.py \\
        ../shared/data/kitti_00_first200 ../shared/data/7scenes_redkitchen_1000 \\
        --out results/sweep_count_default --jobs 2
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Tuple

from _sweep import candidate_runs, med as _med
from pixer_cv.eval.report import md_table

CANDIDATES = (
    "spread:keep=1,pool=1.5",
    "spread:keep=1,pool=2",
    "spread:keep=1,pool=2,rank=response,veto=0.25",
    "spread:keep=0.5,pool=1,floor=1000",
    "spread:keep=0.5,pool=1",
)
ROWS = (("matching", "ORB"), ("matching", "SIFT"), ("matching", "BRISK"), ("matching", "FAST"),
        ("matching", "GFTT"), ("klt", "FAST"), ("klt", "GFTT"), ("klt", "FAST25"),
        ("crosscheck300", "ORB_FT2"))


def _block(seq_dir: str, step: int, frontend: str, det: str, seeds: int,
           candidates: Tuple[str, ...]) -> Dict[str, Any]:
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.frontends import RunOptions
    from pixer_cv.eval.core import VOConfig

    config = VOConfig(estimator="usac")
    if frontend == "crosscheck300":
        config = VOConfig(estimator="usac", matcher="crosscheck", best_n=300)
    opts = RunOptions("klt" if frontend == "klt" else "matching", config)
    return candidate_runs(load_sequence(seq_dir).every(step), det, opts, seeds, candidates)


def row_verdict(base: List[Dict[str, Any]], pix: List[Dict[str, Any]]) -> Dict[str, Any]:
    """One row's ratios and rule checks (medians over seeds; per-seed break check)."""
    ate_r = _med(pix, "rmse_m") / _med(base, "rmse_m")
    rot_r = _med(pix, "rpe_rot_deg") / _med(base, "rpe_rot_deg")
    kp_r = _med(pix, "kp_mean") / _med(base, "kp_mean")
    broke = sum(p["rmse_m"] > 3 * q["rmse_m"] for p, q in zip(pix, base))
    short = sum(p.get("short_frames", 0) for p in pix) > sum(q.get("short_frames", 0) for q in base)
    fails = [name for name, bad in (("ATE", ate_r > 1.10), ("RPE", rot_r > 1.05), ("broken", broke > 0),
                                    ("short", short), ("count", abs(kp_r - 1.0) > 0.05)) if bad]
    return {"ate_ratio": ate_r, "rpe_ratio": rot_r, "kp_ratio": kp_r, "broken": broke, "fails": fails}


def evaluate(blocks: Dict[Tuple[str, str, str], Dict[str, Any]],
             candidates: Tuple[str, ...] = CANDIDATES) -> Tuple[List[Dict[str, Any]], str]:
    """Per-candidate verdicts under the module's rule; returns (verdicts, chosen policy)."""
    verdicts = []
    for pol in candidates:
        violations, below, ratios = [], 0, []
        for (seq, fe, det), b in blocks.items():
            v = row_verdict(b["baseline"], b["pixer"][pol])
            ratios.append(v["rpe_ratio"])
            if v["fails"]:
                violations.append(f"{seq}/{fe}/{det} ({','.join(v['fails'])})")
            if fe == "matching" and v["rpe_ratio"] < 1.0:
                below += 1
        geo = math.exp(sum(math.log(r) for r in ratios) / len(ratios))
        verdicts.append({"policy": pol, "eligible": not violations, "violations": violations,
                         "matching_rpe_below_bare": below, "geo_rpe_ratio": geo})
    key = lambda v: (len(v["violations"]), -v["matching_rpe_below_bare"], v["geo_rpe_ratio"])  # noqa: E731
    return verdicts, min(verdicts, key=key)["policy"]


def summary_md(verdicts, n_match: int) -> List[str]:
    """The per-candidate verdict table (included in docs/policies.md)."""
    lines = ["| policy | eligible | rows violating | matching rows RPE rot < bare | geo-mean RPE rot ratio |",
             "|---|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| `{v['policy']}` | {'yes' if v['eligible'] else 'no'} | "
                     f"{'; '.join(v['violations']) or '—'} | {v['matching_rpe_below_bare']} of {n_match} | "
                     f"{v['geo_rpe_ratio']:.3f} |")
    return lines


def write_md(blocks, verdicts, chosen, path: Path, meta: Dict[str, Any]) -> None:
    n_match = sum(1 for (_, fe, _) in blocks if fe == "matching")
    (path.parent / "summary.md").write_text("\n".join(summary_md(verdicts, n_match)) + "\n", encoding="utf-8")
    lines = [f"# Count-preserving default sweep on {', '.join(meta['sequences'])} (tuned here)", "",
             f"Command: `{meta['command']}` — {meta['wall_s']:.0f} s, {meta['seeds']} seeds, USAC. "
             "Rule: experiments/sweep_count_default.py docstring.", "",
             "| policy | eligible | rows violating | matching rows RPE rot < bare | geo-mean RPE rot ratio |",
             "|---|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| `{v['policy']}` | {'yes' if v['eligible'] else 'no'} | "
                     f"{'; '.join(v['violations']) or '—'} | {v['matching_rpe_below_bare']} of {n_match} | "
                     f"{v['geo_rpe_ratio']:.3f} |")
    lines += ["", f"**Chosen: `{chosen}`**", "", "Per row (medians over seeds; ratio = pixer / bare):", ""]
    cells = []
    for (seq, fe, det), b in blocks.items():
        base = b["baseline"]
        cells.append((seq, fe, det, "bare", f"{_med(base, 'rmse_m'):.3f}", 1, f"{_med(base, 'rpe_rot_deg'):.4f}",
                      1, f"{_med(base, 'kp_mean'):.0f}", 1, 0))
        for pol in meta["candidates"]:
            pix, v = b["pixer"][pol], row_verdict(base, b["pixer"][pol])
            cells.append((seq, fe, det, f"`{pol}`", f"{_med(pix, 'rmse_m'):.3f}", f"{v['ate_ratio']:.3f}",
                          f"{_med(pix, 'rpe_rot_deg'):.4f}", f"{v['rpe_ratio']:.3f}",
                          f"{_med(pix, 'kp_mean'):.0f}", f"{v['kp_ratio']:.3f}", v["broken"]))
    lines += md_table(("sequence", "front-end", "detector", "policy", "ATE m", "ATE ratio", "RPE rot deg",
                       "RPE ratio", "KP", "KP ratio", "broken seeds"), cells)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("driving")
    ap.add_argument("indoor")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--indoor-step", type=int, default=10)
    ap.add_argument("--rerun-rows", default=None,
                    help="FRONTEND:DETECTOR,... — rerun only these rows (every candidate, both "
                         "sequences) into the --out folder's sweep.json, e.g. after a fix")
    ap.add_argument("--render", action="store_true",
                    help="only re-render sweep.md / summary.md from the --out folder's sweep.json")
    args = ap.parse_args()
    if args.render:
        data = json.loads((Path(args.out) / "sweep.json").read_text())
        blocks = {tuple(k.split("/")): b for k, b in data["blocks"].items()}
        verdicts, chosen = evaluate(blocks, tuple(data["meta"]["candidates"]))
        write_md(blocks, verdicts, chosen, Path(args.out) / "sweep.md", data["meta"])
        print((Path(args.out) / "sweep.md").read_text())
        return 0
    if any("vamr" in s for s in (args.driving, args.indoor)):
        raise SystemExit("the desk sequence is held out: the default is reported on it, never swept")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from pixer_cv.eval.executor import worker_init

    seqs = ((args.driving, 1), (args.indoor, args.indoor_step))
    rows = ROWS
    previous = None
    if args.rerun_rows:
        rows = tuple(tuple(r.split(":")) for r in args.rerun_rows.split(","))
        previous = json.loads((out / "sweep.json").read_text())
    keys = [(s, step, fe, det) for s, step in seqs for fe, det in rows]
    heavy = {"BRISK", "SIFT", "ORB"}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn"), initializer=worker_init) as pool:
        futs = {k: pool.submit(_block, k[0], k[1], k[2], k[3], args.seeds, CANDIDATES)
                for k in sorted(keys, key=lambda k: (k[3] not in heavy, k[2] == "klt"))}
        blocks = {(Path(k[0]).name, k[2], k[3]): futs[k].result() for k in keys}
    wall = time.perf_counter() - t0
    if previous is not None:  # keep the other rows, in their order, with the rerun ones replaced
        merged = {tuple(k.split("/")): b for k, b in previous["blocks"].items()}
        merged.update(blocks)
        blocks = merged
        wall += previous["meta"]["wall_s"]
    verdicts, chosen = evaluate(blocks)
    meta = {"sequences": [Path(s).name for s, _ in seqs], "seeds": args.seeds, "wall_s": wall,
            "indoor_step": args.indoor_step, "candidates": list(CANDIDATES),
            "command": f"python experiments/sweep_count_default.py {args.driving} {args.indoor} "
                       f"--out {args.out} --seeds {args.seeds} --jobs {args.jobs} "
                       f"--indoor-step {args.indoor_step}"
                       + (f" (then --rerun-rows {args.rerun_rows})" if args.rerun_rows else "")}
    (out / "sweep.json").write_text(json.dumps(
        {"meta": meta, "verdicts": verdicts, "chosen": chosen,
         "blocks": {"/".join(k): b for k, b in blocks.items()}}, indent=1) + "\n")
    write_md(blocks, verdicts, chosen, out / "sweep.md", meta)
    print((out / "sweep.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
