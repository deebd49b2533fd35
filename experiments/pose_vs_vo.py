"""Does two-view pose quality predict VO? (issue #34 item 2)

    python experiments/pose_vs_vo.py      # after run_count_tables.sh and run_pose_quality.sh

For the 27 count-table rows (3 sequences × matching ORB/SIFT/BRISK/FAST/GFTT, KLT FAST/GFTT/FAST25,
cross-check-300 ORB_FT2), the pose-quality failure-rate difference of a selection and `spread`
(default − spread, bare − spread; pairs of the same frames the table's VO steps over) against the
table's ATE ratio to `spread` (median of 5 seeds), and the same for RPE rotation. Reports the
Spearman rank correlation (48 points: both comparisons of 24 rows; FAST25 has no descriptor) and a scatter plot.
The KLT rows have no descriptor matching: their pose quality is the ratio-test matching proxy
(FAST = FAST + ORB, GFTT = GFTT + ORB; the client's FAST25 has no descriptor and is left out).
Writes results/pose_quality/pose_vs_vo.md and pose_vs_vo.png.
"""
from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COUNT = ROOT / "results" / "count_default"
PQ = ROOT / "results" / "pose_quality"
SEQS = ("kitti", "7scenes", "desk")
ROWS = [("matching", d, "ratio") for d in ("ORB", "SIFT", "BRISK", "FAST", "GFTT")] + \
       [("klt", d, "ratio") for d in ("FAST", "GFTT")] + [("crosscheck300", "ORB_FT2", "cc300")]
"""24 of the 27 rows: the KLT client's FAST25 has no descriptor, so pose-quality cannot match it."""


def _table(seq: str, frontend: str):
    with open(COUNT / f"{seq}_{frontend}" / "table.csv") as fh:
        return {(r["detector"], r["variant"]): r for r in csv.DictReader(fh)}


def _pose(seq: str, kind: str):
    data = json.loads((PQ / f"{seq}_{kind}" / "pose_quality.json").read_text())
    return {r["detector"]: r for r in data["rows"]}


def main() -> int:
    import numpy as np
    from scipy.stats import spearmanr

    points = []
    lines = ["## Does two-view pose quality predict VO? (issue #34 item 2)", "",
             "Command: `python experiments/pose_vs_vo.py` (after `bash experiments/run_count_tables.sh` and "
             "`bash experiments/run_pose_quality.sh`). Per count-table row: the pose-quality failure-rate "
             "difference to `spread` (points; same frames the VO steps over, 3 seeds) and the table's ATE / "
             "RPE-rotation ratio to `spread` (median of 5 seeds). KLT rows: ratio-test matching as the proxy.", "",
             "| sequence | front-end | detector | Δfail default − spread | ATE default / spread | Δfail bare − spread | ATE bare / spread |",
             "|---|---|---|---|---|---|---|"]
    for seq in SEQS:
        pose = {k: _pose(seq, k) for k in ("ratio", "cc300")}
        for frontend, det, kind in ROWS:
            table = _table(seq, frontend)
            vs = pose[kind][det]["vs_spread"]
            spread_ate = float(table[(det, "spread")]["rmse_m"])
            spread_rpe = float(table[(det, "spread")]["rpe_rot_deg"])
            row = [seq, frontend, det]
            for variant, sel in (("pixer", "pixer"), ("baseline", "bare")):
                d_fail = 100 * vs[sel]["failure_diff"]
                ate = float(table[(det, variant)]["rmse_m"]) / spread_ate
                rpe = float(table[(det, variant)]["rpe_rot_deg"]) / spread_rpe
                points.append((seq, frontend, det, sel, d_fail, ate, rpe))
                row += [f"{d_fail:+.1f}", f"{ate:.2f}"]
            lines.append("| " + " | ".join(row) + " |")
    d = np.array([p[4] for p in points])
    ate = np.log([p[5] for p in points])
    rpe = np.log([p[6] for p in points])
    rho_a, p_a = spearmanr(d, ate)
    rho_r, p_r = spearmanr(d, rpe)
    pix = np.array([p[3] == "pixer" for p in points])
    rho_pa, p_pa = spearmanr(d[pix], ate[pix])
    rho_ba, p_ba = spearmanr(d[~pix], ate[~pix])
    lines += ["", f"Spearman ρ of Δfail with log ATE ratio over all {len(points)} points: **{rho_a:.2f}** "
              f"(p = {p_a:.2g}); with log RPE-rotation ratio: **{rho_r:.2f}** (p = {p_r:.2g}). Default − spread "
              f"alone ({int(pix.sum())}): ρ = {rho_pa:.2f} (p = {p_pa:.2g}); bare − spread alone "
              f"({int((~pix).sum())}): ρ = {rho_ba:.2f} (p = {p_ba:.2g})."]
    (PQ / "pose_vs_vo.md").write_text("\n".join(lines) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        for ax, y, label in ((axes[0], ate, "log ATE ratio to spread"), (axes[1], rpe, "log RPE-rot ratio to spread")):
            for sel, marker in (("pixer", "o"), ("bare", "x")):
                m = np.array([p[3] == sel for p in points])
                ax.scatter(d[m], y[m], marker=marker, label=f"{'default' if sel == 'pixer' else 'bare'} − spread")
            ax.axhline(0, color="grey", lw=0.8)
            ax.axvline(0, color="grey", lw=0.8)
            ax.set_xlabel("Δ two-view failure rate vs spread (points)")
            ax.set_ylabel(label)
            ax.legend(fontsize=8)
        axes[0].set_title(f"ATE: Spearman ρ = {rho_a:.2f}")
        axes[1].set_title(f"RPE rotation: Spearman ρ = {rho_r:.2f}")
        fig.tight_layout()
        fig.savefig(PQ / "pose_vs_vo.png", dpi=110)
    except ImportError:
        pass
    print("\n".join(lines))
    return 0 if all(math.isfinite(v) for v in (rho_a, rho_r)) else 1


if __name__ == "__main__":
    sys.exit(main())
