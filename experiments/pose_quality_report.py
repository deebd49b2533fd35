"""The choice rule of issue #34 item 4 over the declared candidates (results/pose_quality/DECLARED.md).

    python experiments/pose_quality_report.py        # after bash experiments/run_pose_quality.sh

Reads every ``results/pose_quality/<seq>_ratio`` run (the matching VO's matcher, the five
detectors ORB/SIFT/BRISK/FAST/GFTT), and writes ``report.md`` (per sequence and pooled: failure
rate of each selection, its difference to `spread` with the 95 % cluster-bootstrap interval,
the sign test; dev rows where a candidate is worse than `spread` beyond its interval) and
``summary.md`` (the table the README includes). Training sequences: KITTI 06, KITTI 01,
7-Scenes; dev: KITTI 00, desk. The cross-check client and the half-count runs are reported
beside, not used by the rule.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PQ = ROOT / "results" / "pose_quality"
TRAINING = ("kitti06", "kitti01", "7scenes")
DEV = ("kitti", "desk")
DETECTORS = ("ORB", "SIFT", "BRISK", "FAST", "GFTT")
LABEL = {"kitti06": "KITTI 06 (train)", "kitti01": "KITTI 01 (train)", "7scenes": "7-Scenes (train)",
         "kitti": "KITTI 00 (dev)", "desk": "desk (dev)"}


def _rows(name: str, kind: str = "ratio"):
    path = PQ / f"{name}_{kind}" / "pose_quality.json"
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    return [r for r in data["rows"] if r["detector"] in DETECTORS or kind != "ratio"], data["meta"]


def _fmt(e) -> str:
    lo, hi = e["interval"]
    return f"{100 * e['failure_diff']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def main() -> int:
    from pixer_cv.eval.pose_quality import paired_vs

    runs = {n: _rows(n) for n in TRAINING + DEV}
    missing = [n for n, r in runs.items() if r is None]
    if missing:
        print(f"missing runs: {missing} (bash experiments/run_pose_quality.sh)", file=sys.stderr)
        return 1
    names = [s for s in runs["kitti"][0][0]["selections"] if s != "spread"]
    lines = ["## Two-view pose failures of the declared candidates (issue #34)", "",
             "Command: `bash experiments/run_pose_quality.sh && python experiments/pose_quality_report.py`. "
             "Candidates and rule declared before any dev measurement (`results/pose_quality/DECLARED.md`). "
             "Ratio-test matching (the VO tables' matcher), USAC, 3 seeds, ORB/SIFT/BRISK/FAST/GFTT; KITTI step 1, "
             "indoor step 5 (stride 5). Failure = no pose or pose error > 10°. Δ = failure rate − `spread`'s, in "
             "points, [95 % cluster-bootstrap interval over frame pairs]; W/L = pairs with lower / higher median "
             "error than `spread`.", "",
             "| pooled over detectors | pairs × det × seeds | " + " | ".join(f"`{n}` fail % (Δ)" for n in names)
             + " | `spread` fail % |", "|---|---|" + "---|" * (len(names) + 1)]
    pooled = {}
    for seq in TRAINING + DEV:
        rows = runs[seq][0]
        vs = paired_vs(rows)
        pooled[seq] = vs
        cells = [f"{100 * vs[n]['failure_rate']:.1f} ({_fmt(vs[n])})" for n in names]
        lines.append(f"| {LABEL[seq]} | {vs[names[0]]['cases']} | " + " | ".join(cells)
                     + f" | {100 * vs[names[0]]['reference_failure_rate']:.1f} |")
    for label, group in (("training (3)", TRAINING), ("dev (2)", DEV), ("training + dev", TRAINING + DEV)):
        rows = [r for s in group for r in runs[s][0]]
        vs = paired_vs(rows)
        pooled[label] = vs
        cells = [f"{100 * vs[n]['failure_rate']:.1f} ({_fmt(vs[n])})" for n in names]
        lines.append(f"| **{label}** | {vs[names[0]]['cases']} | " + " | ".join(cells)
                     + f" | {100 * vs[names[0]]['reference_failure_rate']:.1f} |")
    lines += ["", "Per dev row (sequence × detector): Δ failure vs `spread` [95 % interval]; **bold** = worse "
              "than `spread` beyond the interval.", "",
              "| dev row | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
    worse = {n: [] for n in names}
    for seq in DEV:
        for r in runs[seq][0]:
            cells = []
            for n in names:
                e = r["vs_spread"][n]
                bad = e["interval"][0] > 0
                if bad:
                    worse[n].append(f"{seq} {r['detector']}")
                cells.append(("**" + _fmt(e) + "**") if bad else _fmt(e))
            lines.append(f"| {LABEL[seq]} {r['detector']} | " + " | ".join(cells) + " |")
    all_vs = pooled["training + dev"]
    beats = {n: all_vs[n]["interval"][1] < 0 for n in names}
    dev_beats = {n: all(pooled[s][n]["interval"][1] < 0 for s in DEV) for n in names}
    lines += ["", "Rule (item 4): lowest pooled failure on training + dev, no dev row worse than `spread` beyond "
              "its interval, the 27 VO rows within the bar; acceptance: below `spread` with the interval "
              "excluding zero on each dev sequence.", ""]
    for n in [n for n in names if n not in ("bare", "random")]:
        lines.append(f"- `{n}`: pooled Δ {_fmt(all_vs[n])}; pooled interval below zero: "
                     f"{'yes' if beats[n] else 'no'}; below on both dev sequences: {'yes' if dev_beats[n] else 'no'}; "
                     f"dev rows worse than spread: {', '.join(worse[n]) or 'none'}")
    for kind, title in (("cc300", "The cross-check client (ORB_FT2, 300 best cross-checked matches)"),
                        ("half", "Half the count (item 5): `pixer` = S-ranked half, controls at the same half, "
                                 "`bare` at its full count")):
        got = [(s, _rows(s, kind)) for s in TRAINING + DEV]
        got = [(s, g) for s, g in got if g is not None]
        if not got:
            continue
        lines += ["", f"### {title}", ""]
        sel = [x for x in got[0][1][0][0]["selections"] if x != "spread"]
        lines += ["| sequence | " + " | ".join(f"`{x}` fail % (Δ)" for x in sel) + " | `spread` fail % |",
                  "|---|" + "---|" * (len(sel) + 1)]
        for s, (rows, _) in got:
            vs = paired_vs(rows)
            lines.append(f"| {LABEL[s]} | " + " | ".join(f"{100 * vs[x]['failure_rate']:.1f} ({_fmt(vs[x])})" for x in sel)
                         + f" | {100 * vs[sel[0]]['reference_failure_rate']:.1f} |")
    text = "\n".join(lines) + "\n"
    (PQ / "report.md").write_text(text)
    head = next(k for k, ln in enumerate(lines) if ln.startswith("| pooled over detectors"))
    summary = lines[head:head + 2 + len(TRAINING + DEV) + 3]
    (PQ / "summary.md").write_text("\n".join(summary) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
