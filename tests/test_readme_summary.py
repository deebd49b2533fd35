"""scripts/readme_summary.py: the README's claim and table from result files (exact values)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("readme_summary", ROOT / "scripts" / "readme_summary.py")
rs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rs)

POSE = """| pooled | pairs × det × seeds | `bare` fail % (Δ) | `pixer` fail % (Δ) | `random` fail % (Δ) | `spread` fail % |
|---|---|---|---|---|---|
| KITTI 00 (dev) | 10 | 9.0 (+1.0 [+0.5, +2.0]) | 7.5 (-0.5 [-1.0, +0.0]) | 8.0 (+0.0 [-1.0, +1.0]) | 8.0 |
| **training + dev** | 120 | 40.2 (+0.9 [+0.3, +1.4]) | 39.1 (-0.2 [-0.8, +0.3]) | 1.0 (+0.0 [+0.0, +0.0]) | 39.3 |
"""
COUNT = """| sequence | front-end | detector | ATE m: bare / default / `spread` | RPE | verdict |
|---|---|---|---|---|---|
| KITTI 00 (tuned here) | matching | ORB | 3.0 / 1.0 / 1.0 | x | ok |
| desk (held out) | matching | ORB | 0.100 / 0.200 / 0.050 | x | ok |
| desk (held out) | KLT | FAST | 0.100 / 0.050 / 0.200 | x | ok |
| desk (held out) | KLT | GFTT | 0.100 / 0.100 / 0.100 | x | ok |
"""
BENCH = """Machine: Some CPU, 2 cores; 2026-12-16

| ratio | value | target |
|---|---|---|
| ORB wrapped / bare detectAndCompute | 1.56 (min) / 1.57 (median) | ≤ 2.0 |
| ORB wrapped-half / bare detectAndCompute | 1.01 (min) / 1.11 (median) |  |
"""


def test_pose_failures_reads_the_named_row():
    got = rs.pose_failures(POSE)
    assert got == {"cases": (120.0, None), "bare": (40.2, (0.9, 0.3, 1.4)),
                   "pixer": (39.1, (-0.2, -0.8, 0.3)), "spread": (39.3, None)}
    with pytest.raises(ValueError, match="no row"):
        rs.pose_failures(POSE, row="**nope**")


def test_desk_ate_geometric_means():
    # default / bare: 2, 0.5, 1 → geo-mean 1; spread / bare: 0.5, 2, 1 → 1; default < spread once
    n, geo_default, geo_spread, below = rs.desk_ate(COUNT)
    assert (n, below) == (3, 1)
    assert geo_default == pytest.approx(1.0, abs=1e-12) and geo_spread == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="desk"):
        rs.desk_ate(COUNT.replace("desk (held out)", "desk"))


def test_orb_cost_median_and_missing_spread():
    assert rs.orb_cost(BENCH) == {"machine": "Some CPU, 2 cores", "default": "1.57"}


def test_claim_branches():
    pose = rs.pose_failures(POSE)
    text = rs.claim(pose)
    assert "fail +0.9 [+0.3, +1.4] points more often" in text and "includes zero" in text
    pose["pixer"] = (38.0, (-1.0, -1.5, -0.2))
    pose["bare"] = (40.0, (0.1, -0.2, 0.4))
    text = rs.claim(pose)
    assert "fewer failures, the interval excludes zero" in text and "shows no clear gain" in text
    pose["pixer"] = (41.0, (1.0, 0.0 + 0.2, 1.5))
    assert "more failures, the interval excludes zero" in rs.claim(pose)


def test_table_exact():
    text = rs.table(rs.pose_failures(POSE), rs.desk_ate(COUNT), rs.orb_cost(BENCH))
    rows = text.splitlines()
    assert rows[2].endswith("| 40.2 % (+0.9 [+0.3, +1.4]) | 39.1 % (-0.2 [-0.8, +0.3]) | 39.3 % |")
    assert "120 pair × detector × seed cases" in rows[2]
    assert rows[3] == "| VO ATE ÷ bare, held-out desk (3 rows, geometric mean) | 1 | 1.00 | 1.00 |"
    assert rows[4].endswith("| 1 | 1.57 | not benchmarked yet |") and "Some CPU, 2 cores" in rows[4]
    assert "on 1 of the 3 desk rows" in text


def test_the_shipped_results_parse():
    """The repository's own result files give both outputs (what build_docs.py writes)."""
    out = {k: make() for k, make in rs.generated(ROOT).items()}
    assert set(out) == {"results/readme_claim.md", "results/readme_table.md"}
    assert (ROOT / "results/readme_table.md").read_text(encoding="utf-8") == out["results/readme_table.md"] + "\n"
