"""pose_report: the Markdown tables (pooled rows printed once, the primary statistic and the
power line formatted by hand)."""
from __future__ import annotations

import math

from pixer_cv.eval.pose_quality import paired_vs, summary_of
from pixer_cv.eval.pose_report import markdown, power_line


def _row(seq, a):
    per = {"spread": {"error": [[2.0], [5.0], [20.0]], "rot": [[0.1]] * 3, "direction": [[2.0], [5.0], [20.0]],
                      "inliers": [[50]] * 3, "coverage": [[10]] * 3, "keypoints": [100] * 3},
           "pixer": {"error": [[a], [5.0], [1.0]], "rot": [[0.1]] * 3, "direction": [[a], [5.0], [1.0]],
                     "inliers": [[50]] * 3, "coverage": [[10]] * 3, "keypoints": [100] * 3}}
    row = {"sequence": seq, "detector": "ORB", "pairs": [[0, 1], [1, 2], [2, 3]], "per_pair": per,
           "selections": ["pixer", "spread"]}
    row["summary"] = {n: summary_of(r) for n, r in per.items()}
    row["vs_spread"] = paired_vs([row], n_boot=200)
    return row


META = {"policy": "auto", "candidates": [], "steps": [1], "frames": None, "seeds": 1,
        "matcher": "crosscheck", "estimator": "ransac"}


def _pooled(rows):
    by = {}
    for r in rows:
        by.setdefault(r["sequence"], []).append(r)
    return {"by_sequence": {s: paired_vs(rs, n_boot=200) for s, rs in by.items()}, "all": paired_vs(rows, n_boot=200)}


def test_pooled_all_rows_are_printed_once():
    """Issue #40: with one sequence the "all" rows repeated the sequence's rows (failed before:
    printed twice); with two sequences each "all" row appears once."""
    one = [_row("s", 1.0)]
    text = markdown(one, _pooled(one), META)
    assert sum(line.startswith("| all |") for line in text.splitlines()) == 0
    assert sum(line.startswith("| s | pixer |") for line in text.splitlines()) == 1
    two = [_row("s", 1.0), _row("t", 30.0)]
    lines = markdown(two, _pooled(two), META).splitlines()
    assert sum(line.startswith("| all | pixer |") for line in lines) == 1


def test_pooled_columns_by_hand():
    """pixer [1, 5, 1] vs spread [2, 5, 20]: Δ log err = (ln 1.5 − ln 2.5 + 0 + ln 1.5 − ln 20.5)/3;
    failures > 5°: spread 1 (20), pixer 0 → −33.3 points; > 10°: −33.3; > 20°: 0 − 0 = 0;
    sign test over 3 pairs: 2 wins, 0 losses, 1 tie; power: d = (0, 0, −1), se = √(3/2 · (1/9 +
    1/9 + 4/9)) / 3 = 1/3, mde = 2.8016/3 relative to spread's 1/3 → 280 %."""
    row = _row("s", 1.0)
    line = next(x for x in markdown([row], _pooled([row]), META).splitlines() if x.startswith("| s | pixer | 3 |"))
    mean = (2 * math.log(1.5) - math.log(2.5) - math.log(20.5)) / 3
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[:6] == ["s", "pixer", "3", "3", "0.0", "33.3"]
    assert cells[6].startswith(f"{mean:+.3f} [")
    assert cells[7].startswith("-33.3 [") and cells[8].startswith("-33.3 [") and cells[9] == "+0.0 [+0.0, +0.0]"
    assert cells[10] == "≥ 280 %" and cells[11] == "2/0 p=0.5"
    assert power_line({"power": {"relative": math.inf}}) == "—"
