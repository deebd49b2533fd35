"""Issue #46 item 6: the two client patterns with wrap()'s default, judged as declared in
results/client_patterns/DECLARED.md (committed before the runs).

    bash experiments/run_client_patterns.sh && python experiments/client_patterns_report.py

Per row (sequence × client × detector, 5 seeds paired by seed): the median ATE and RPE-rotation
ratios of the default to bare, how many seeds have the default worse, frames short of 300
matches (cross-check), and the verdict: **worse beyond noise** when all seeds are worse on ATE
or on RPE rotation (a one-sided sign test, p = 1/32 at 5 seeds) or the default is short of
matches on more frames; else within noise. Writes results/client_patterns/report.md.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Sequence

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "client_patterns"
SEQS = (("kitti", "KITTI 00"), ("desk", "desk"), ("7scenes", "7-Scenes"))
CLIENTS = (("klt", "KLT, re-detect below 1500"), ("crosscheck300", "cross-check, 300 best"))


def _median(v: Sequence[float]) -> float:
    s = sorted(v)
    m = len(s) // 2
    return s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])


def verdict(bare: List[Dict[str, Any]], default: List[Dict[str, Any]]) -> Dict[str, Any]:
    """The declared verdict of one row from its per-seed summaries (seed k with seed k)."""
    if len(bare) != len(default) or not bare:
        raise ValueError(f"a row pairs seed by seed: {len(bare)} bare vs {len(default)} default")
    worse_ate = sum(d["rmse_m"] > b["rmse_m"] for b, d in zip(bare, default))
    worse_rot = sum(d["rpe_rot_deg"] > b["rpe_rot_deg"] for b, d in zip(bare, default))
    short_b = sum(int(b.get("short_frames", 0)) for b in bare)
    short_d = sum(int(d.get("short_frames", 0)) for d in default)
    n = len(bare)
    worse = worse_ate == n or worse_rot == n or short_d > short_b
    return {"ate_ratio": _median([d["rmse_m"] for d in default]) / _median([b["rmse_m"] for b in bare]),
            "rot_ratio": _median([d["rpe_rot_deg"] for d in default]) / _median([b["rpe_rot_deg"] for b in bare]),
            "seeds_worse_ate": worse_ate, "seeds_worse_rot": worse_rot, "seeds": n,
            "short_bare": short_b, "short_default": short_d, "worse_beyond_noise": worse}


def main() -> int:
    lines = ["# The two client patterns with wrap()'s default (issue #46 item 6)", "",
             "Declared in `DECLARED.md` before the runs. Commands: `bash experiments/run_client_patterns.sh && "
             "python experiments/client_patterns_report.py`. Plain `cv2.RANSAC`, 5 seeds paired by seed; "
             "*worse beyond noise*: all 5 seeds worse on ATE or on RPE rotation (one-sided sign test, "
             "p = 1/32), or more frames short of 300 matches.", "",
             "| sequence | client | detector | ATE default ÷ bare (median) | seeds worse (ATE) | RPE rot ÷ bare | seeds worse (rot) | short frames bare / default | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    rows = worse = 0
    missing = []
    for s, label in SEQS:
        for c, c_label in CLIENTS:
            path = OUT / f"{s}_{c}" / "seeds.json"
            if not path.is_file():
                missing.append(f"{s}_{c}")
                continue
            runs = {(r["detector"], r["variant"]): r["seeds"] for r in json.loads(path.read_text())}
            for det in dict.fromkeys(d for d, _ in runs):
                v = verdict(runs[(det, "baseline")], runs[(det, "default")])
                rows += 1
                worse += v["worse_beyond_noise"]
                short = f"{v['short_bare']} / {v['short_default']}" if c == "crosscheck300" else "—"
                lines.append(f"| {label} | {c_label} | {det} | {v['ate_ratio']:.2f} | {v['seeds_worse_ate']}/{v['seeds']} | "
                             f"{v['rot_ratio']:.3f} | {v['seeds_worse_rot']}/{v['seeds']} | {short} | "
                             f"{'**worse beyond noise**' if v['worse_beyond_noise'] else 'within noise or better'} |")
    lines += ["", f"**{rows - worse} of {rows} rows not worse than bare beyond their noise.**"
              + (f" Not run: {', '.join(missing)}." if missing else "")]
    (OUT / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
