"""Does wrap()'s default hurt VO code tuned to its detector? The drop-in-safety verdict from
the two default tables, written to results/drop_in_report.md (included in docs/results.md by
``python scripts/build_docs.py``).

    bash experiments/run_tables.sh default_matching default_klt     # the tables (~30 min)
    python experiments/drop_in_report.py                             # this report

Per row (sequence × front-end × detector, medians over 5 seeds): ATE and RPE-rotation ratios of
the default to the bare detector, seeds that break (ATE > 3× that seed's bare ATE), the share of
keypoints dropped, and the equal-count controls (random, response, spread) beside the default.
Bar: ATE ratio ≤ 1.10, RPE ratio ≤ 1.05, no broken seed.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Dict, List, Tuple

ROOT = Path(__file__).resolve().parents[1]
TABLES = (("matching", ROOT / "results" / "default_matching"), ("KLT", ROOT / "results" / "default_klt"))


def _load(folder: Path) -> Dict[Tuple[str, str, str], List[dict]]:
    rows = json.loads((folder / "seeds.json").read_text())
    return {(r["sequence"], r["detector"], r["variant"]): r["seeds"] for r in rows}


def _med(runs: List[dict], key: str) -> float:
    from pixer_cv.eval.report import median_of

    return median_of(runs, key)


def report() -> Tuple[str, Dict[str, int]]:
    lines = ["## The previous default: `spread-keep:0.5` (halving, retired) — drop-in safety", "",
             "Commands: `bash experiments/run_tables.sh default_matching default_klt` (both sequences, "
             "5 seeds, OpenCV USAC, every control; tables in `results/default_matching/` and "
             "`results/default_klt/`), then `python experiments/drop_in_report.py` (this section). "
             "KITTI 00 is the sequence the default was chosen on (*tuned here*); the desk sequence "
             "is held out. KLT rows: FAST / GFTT keypoints tracked with pyramidal Lucas–Kanade, "
             "re-detected below 1500 tracks; their seeds also move the start frame (0, 3, …, 12); "
             "KP = keypoints per detection.", "",
             "| sequence | front-end | detector | ATE bare m | ATE default m | ratio | RPE rot bare ° | RPE rot default ° | ratio | broken seeds | KP dropped % | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    counts = {"rows": 0, "pass": 0, "kitti_matching_rpe_lower": 0, "kitti_min_drop": 100}
    summary = ["| sequence | front-end | detector | ATE m: bare / default / `spread` | RPE rot °: bare / default / `spread` | keypoints kept |",
               "|---|---|---|---|---|---|"]
    ctrl_lines = ["", "Equal-count controls at the default's keypoint count (medians over seeds; "
                  "`spread` = the same grid ranked by detector response, no network):", "",
                  "| sequence | front-end | detector | ATE default / random / response / spread m | RPE rot default / random / response / spread ° |",
                  "|---|---|---|---|---|"]
    for fe, folder in TABLES:
        if not (folder / "seeds.json").is_file():
            lines.append(f"| (missing: {folder.relative_to(ROOT)}) | | | | | | | | | | | |")
            continue
        runs = _load(folder)
        keys = sorted({(s, d) for s, d, _ in runs}, key=lambda k: (k[0], list(runs).index((k[0], k[1], "baseline"))))
        for seq, det in keys:
            base, pix = runs[(seq, det, "baseline")], runs[(seq, det, "pixer")]
            ate_b, ate_p = _med(base, "rmse_m"), _med(pix, "rmse_m")
            rot_b, rot_p = _med(base, "rpe_rot_deg"), _med(pix, "rpe_rot_deg")
            broken = sum(p["rmse_m"] > 3 * b["rmse_m"] for p, b in zip(pix, base))
            drop = 100 * (1 - _med(pix, "kp_mean") / _med(base, "kp_mean"))
            bad = []
            if ate_p > 1.10 * ate_b:
                bad.append(f"ATE +{100 * (ate_p / ate_b - 1):.0f} %")
            if rot_p > 1.05 * rot_b:
                bad.append(f"RPE +{100 * (rot_p / rot_b - 1):.0f} %")
            if broken:
                bad.append(f"{broken} broken")
            counts["rows"] += 1
            counts["pass"] += not bad
            if seq.startswith("kitti"):
                counts["kitti_min_drop"] = min(counts["kitti_min_drop"], drop)
                if fe == "matching" and rot_p < rot_b:
                    counts["kitti_matching_rpe_lower"] += 1
            lines.append(f"| {seq} | {fe} | {det} | {ate_b:.3f} | {ate_p:.3f} | {ate_p / ate_b:.2f} | "
                         f"{rot_b:.3f} | {rot_p:.3f} | {rot_p / rot_b:.2f} | {broken} | {drop:.0f} | "
                         f"{'ok' if not bad else ', '.join(bad)} |")
            spread = runs.get((seq, det, "spread"), pix)
            short = "KITTI 00" if seq.startswith("kitti") else "desk"
            summary.append(f"| {short} | {fe} | {det} | {ate_b:.3f} / {ate_p:.3f} / {_med(spread, 'rmse_m'):.3f} | "
                           f"{rot_b:.3f} / {rot_p:.3f} / {_med(spread, 'rpe_rot_deg'):.3f} | {100 - drop:.0f} % |")
            ctrl = [runs.get((seq, det, v)) for v in ("pixer", "random", "response", "spread")]
            if all(ctrl):
                rp, rr, rs, rsp = (_med(c, "rpe_rot_deg") for c in ctrl)
                ap, asp = _med(ctrl[0], "rmse_m"), _med(ctrl[3], "rmse_m")
                counts["rpe_beats_random_and_response"] = counts.get("rpe_beats_random_and_response", 0) + (rp < rr and rp < rs)
                counts["ate_beats_spread"] = counts.get("ate_beats_spread", 0) + (ap < asp)
                counts["rpe_beats_spread"] = counts.get("rpe_beats_spread", 0) + (rp < rsp)
                counts["max_rpe_gap_to_spread"] = max(counts.get("max_rpe_gap_to_spread", 0.0), abs(rp - rsp))
                ctrl_lines.append(
                    f"| {seq} | {fe} | {det} | " + " / ".join(f"{_med(c, 'rmse_m'):.3f}" for c in ctrl)
                    + " | " + " / ".join(f"{_med(c, 'rpe_rot_deg'):.3f}" for c in ctrl) + " |")
    lines.append("")
    lines.append(f"**{counts['pass']} of {counts['rows']} rows** within the bar (ATE ≤ +10 %, RPE rotation "
                 f"≤ +5 %, no broken seed). On KITTI the default lowers RPE rotation for "
                 f"{counts['kitti_matching_rpe_lower']} of 5 matching rows and drops at least "
                 f"{counts['kitti_min_drop']:.0f} % of every detector's keypoints.")
    ctrl_lines.append("")
    ctrl_lines.append(
        f"Default vs the controls over the {counts['rows']} rows: RPE rotation below both `random` and "
        f"`response` in {counts.get('rpe_beats_random_and_response', 0)}; below `spread` in "
        f"{counts.get('rpe_beats_spread', 0)} (largest gap to `spread` {counts.get('max_rpe_gap_to_spread', 0):.3f}°); "
        f"ATE below `spread` in {counts.get('ate_beats_spread', 0)}.")
    counts["summary"] = "\n".join(summary) + "\n"
    return "\n".join(lines + ctrl_lines) + "\n", counts


def main() -> int:
    text, counts = report()
    (ROOT / "results" / "drop_in_report.md").write_text(text, encoding="utf-8")
    (ROOT / "results" / "drop_in_summary.md").write_text(counts.pop("summary"), encoding="utf-8")
    print(text)
    print(json.dumps(counts), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
