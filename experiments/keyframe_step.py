"""Choose the indoor keyframe rule (a frame step) on 7-Scenes RedKitchen (a training sequence).

Bare SIFT, descriptor-matching VO, USAC, seed 0, for several frame steps; the step with the
lowest ATE is the indoor rule of the evaluation tables (the desk inherits it: chosen here, not
there). Reports ATE and RPE translation direction per step.

    .venv/bin/python experiments/keyframe_step.py ../shared/data/7scenes_redkitchen_1000 \
        --out results/keyframe_7scenes
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seq_dir")
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", default="1,5,10,15")
    ap.add_argument("--detector", default="SIFT")
    ap.add_argument("--report-only", action="store_true",
                    help="a held-out sequence: report the steps, choose nothing")
    args = ap.parse_args()
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.report import md_table
    from pixer_cv.eval.vo import run_vo

    seq = load_sequence(args.seq_dir)
    rows = []
    for step in (int(s) for s in args.steps.split(",")):
        t0 = time.perf_counter()
        res = run_vo(seq.every(step), features.create(args.detector), estimator="usac")
        rows.append({"step": step, "frames": res.frames, "ate_m": res.ate_rmse_m,
                     "rpe_rot_deg": res.rpe_rot_deg, "rpe_dir_deg": res.rpe_trans_dir_deg,
                     "length_m": res.trajectory_length_m, "wall_s": time.perf_counter() - t0})
        print(rows[-1], flush=True)
    best = min(rows, key=lambda r: r["ate_m"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "keyframe.json").write_text(json.dumps(
        {"rows": rows, "chosen_step": None if args.report_only else best["step"]}, indent=1) + "\n")
    what = "reported (held out, nothing chosen)" if args.report_only else "chosen"
    flag = " --report-only" if args.report_only else ""
    lines = [f"Frame step {what} on {seq.name}, bare {args.detector}, matching "
             "VO, USAC, seed 0. Command: `.venv/bin/python experiments/keyframe_step.py "
             f"{args.seq_dir} --out {args.out} --steps {args.steps}{flag}`.", ""]
    lines += md_table(("frame step", "frames", "ATE m", "RPE rot °", "RPE trans. direction °", "GT length m"),
                      ((r["step"], r["frames"], f"{r['ate_m']:.3f}", f"{r['rpe_rot_deg']:.3f}",
                        f"{r['rpe_dir_deg']:.1f}", f"{r['length_m']:.2f}") for r in rows))
    chosen = [] if args.report_only else ["", f"Chosen: step {best['step']} (lowest ATE)."]
    text = "\n".join(lines + chosen) + "\n"
    (out / "keyframe.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
