"""The drop-in verdict of the count-preserving default (issue #21) from the tables of
``experiments/run_count_tables.sh``, written to results/count_default/report.md.

    bash experiments/run_count_tables.sh          # the tables
    python experiments/count_report.py            # this report (+ replaced-keypoint shares)

Per row (sequence × front-end × detector, medians over 5 seeds): ATE and RPE-rotation ratios of
the default to the bare detector, broken seeds (ATE > 3× that seed's bare ATE), frames short of
the 300 best matches (cross-check row), keypoints per frame vs bare, and the equal-count
controls drawn from the same candidates. Bar (issue #21): ATE ratio ≤ 1.10, RPE ratio ≤ 1.05,
no broken seed, never short of matches where bare is not. Also: on KITTI 00, the share of the
default's keypoints the bare detector did not return (every 10th frame).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Dict, List

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "count_default"
SEQS = (("kitti", "KITTI 00 (tuned here)"), ("7scenes", "7-Scenes (tuned here)"), ("desk", "desk (held out)"))
FRONTENDS = (("matching", "matching"), ("klt", "KLT"), ("crosscheck300", "cross-check 300"))


def _med(runs: List[dict], key: str) -> float:
    from pixer_cv.eval.report import median_of

    return median_of(runs, key)


def replaced_share(seq_dir: str, step: int = 10) -> Dict[str, float]:
    """Share of the default's keypoints not among the bare detector's, per detector."""
    import numpy as np

    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence

    seq = load_sequence(seq_dir).every(step)
    model = pixer_cv.Pixer.from_pretrained()
    out = {}
    for name in features.HANDCRAFTED:
        bare, wrapped = features.create(name), pixer_cv.wrap(features.create(name), model=model)
        shares = []
        for i in range(len(seq)):
            img = seq.image(i)
            kb = {(round(k.pt[0], 2), round(k.pt[1], 2)) for k in bare.detectAndCompute(img, None)[0]}
            kw = [(round(k.pt[0], 2), round(k.pt[1], 2)) for k in wrapped.detectAndCompute(img, None)[0]]
            shares.append(np.mean([k not in kb for k in kw]) if kw else 0.0)
        out[name] = float(np.mean(shares))
    return out


def main() -> int:
    from pixer_cv.eval.budget_rule import count_row_ok
    from pixer_cv.policies import PIXER

    lines = [f"## The count-preserving learned selection `pixer` = `{PIXER}` (the default until issue #46; the "
             "table's `pixer` rows) — drop-in safety", "",
             "Commands: `bash experiments/run_count_tables.sh` (5 seeds, USAC, every control; the "
             "controls choose from the same over-detected candidates and return the same count), "
             "then `python experiments/count_report.py`. Indoor sequences: every 5th frame (the "
             "keyframe rule chosen on 7-Scenes). KLT seeds also move the start frame.", "",
             "| sequence | front-end | detector | ATE m bare / default | ratio | RPE rot ° bare / default | ratio | broken seeds | short frames bare / default | KP bare / default | ATE m random / response / spread | RPE rot ° random / response / spread | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    summary = ["| sequence | front-end | detector | ATE m: bare / default / `spread` | RPE rot °: bare / default / `spread` | verdict |",
               "|---|---|---|---|---|---|"]
    n_rows = n_pass = 0
    kitti_lower = 0
    for s, label in SEQS:
        for fe, fe_label in FRONTENDS:
            path = OUT / f"{s}_{fe}" / "seeds.json"
            if not path.is_file():
                lines.append(f"| {label} | {fe_label} | (missing {path.relative_to(ROOT)}) |" + " |" * 10)
                continue
            rows = json.loads(path.read_text())
            runs = {(r["detector"], r["variant"]): r["seeds"] for r in rows}
            for det in dict.fromkeys(r["detector"] for r in rows):
                base, pix = runs[(det, "baseline")], runs[(det, "pixer")]
                ate_r = _med(pix, "rmse_m") / _med(base, "rmse_m")
                rot_r = _med(pix, "rpe_rot_deg") / _med(base, "rpe_rot_deg")
                broke = sum(p["rmse_m"] > 3 * q["rmse_m"] for p, q in zip(pix, base))
                sb = sum(q.get("short_frames", 0) for q in base)
                sp = sum(p.get("short_frames", 0) for p in pix)
                ok = count_row_ok(base, pix)  # the bar: pixer_cv.eval.budget_rule
                n_rows += 1
                n_pass += ok
                if s == "kitti" and fe == "matching" and rot_r < 1.0:
                    kitti_lower += 1
                ctrl = [runs.get((det, c)) for c in ("random", "response", "spread")]
                c_ate = " / ".join(f"{_med(c, 'rmse_m'):.3f}" if c else "—" for c in ctrl)
                c_rot = " / ".join(f"{_med(c, 'rpe_rot_deg'):.3f}" if c else "—" for c in ctrl)
                short = f"{sb} / {sp}" if fe == "crosscheck300" else "—"
                sp_runs = runs.get((det, "spread"))
                sp_ate = f"{_med(sp_runs, 'rmse_m'):.3f}" if sp_runs else "—"
                sp_rot = f"{_med(sp_runs, 'rpe_rot_deg'):.3f}" if sp_runs else "—"
                summary.append(f"| {label} | {fe_label} | {det} | {_med(base, 'rmse_m'):.3f} / "
                               f"{_med(pix, 'rmse_m'):.3f} / {sp_ate} | {_med(base, 'rpe_rot_deg'):.3f} / "
                               f"{_med(pix, 'rpe_rot_deg'):.3f} / {sp_rot} | {'ok' if ok else '**miss**'} |")
                lines.append(
                    f"| {label} | {fe_label} | {det} | {_med(base, 'rmse_m'):.3f} / {_med(pix, 'rmse_m'):.3f} | "
                    f"{ate_r:.2f} | {_med(base, 'rpe_rot_deg'):.3f} / {_med(pix, 'rpe_rot_deg'):.3f} | {rot_r:.2f} | "
                    f"{broke} | {short} | {_med(base, 'kp_mean'):.0f} / {_med(pix, 'kp_mean'):.0f} | {c_ate} | {c_rot} | "
                    f"{'ok' if ok else '**miss**'} |")
    lines += ["", f"**{n_pass} of {n_rows} rows within the bar**; KITTI 00 matching rows with RPE "
              f"rotation below bare: **{kitti_lower} of 5**."]
    kitti = ROOT.parent / "shared" / "data" / "kitti_00_first200"
    if kitti.is_dir() and "--no-share" not in sys.argv:
        share = replaced_share(str(kitti))
        lines += ["", "Share of the default's keypoints that the bare detector did not return "
                  "(KITTI 00, every 10th frame): " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in share.items()) + "."]
    (OUT / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    summary += ["", lines[-1] if lines[-1].startswith("Share") else "",
                f"{n_pass} of {n_rows} rows within the bar (ATE ≤ 1.10 ×, RPE rotation ≤ 1.05 × bare, "
                "no broken seed, never short of matches where bare is not); "
                f"KITTI 00 matching rows with lower RPE rotation than bare: {kitti_lower} of 5."]
    (OUT / "summary.md").write_text("\n".join(x for x in summary if x is not None) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
