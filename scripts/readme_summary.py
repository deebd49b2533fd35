"""The README's claim and results table, computed from the result files (run by build_docs.py).

    python scripts/readme_summary.py      # print both; scripts/build_docs.py writes them

Sources (each written by the command its docs section names):

* ``results/pose_quality/summary.md`` — two-view pose failures per pair, paired against
  ``spread`` (cluster-bootstrap 95 % intervals), row ``**training + dev**``;
* ``results/count_default/summary.md`` — VO ATE per row; the held-out desk rows;
* ``BENCH`` (one CPU's file in benchmarks/results/) — wrapped / bare ORB ``detectAndCompute`` (median ratio).

Outputs: ``results/readme_claim.md`` (what the learning adds, with its interval) and
``results/readme_table.md`` (bare / default / ``spread``), included by README.md.
"""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

ROOT = Path(__file__).resolve().parents[1]
POSE = "results/pose_quality/summary.md"
COUNT = "results/count_default/summary.md"
BENCH = "benchmarks/results/x86_64-avx2.md"  # the CPU the README cites (one file per ISA)
POSE_ROW = "**training + dev**"
DESK = "desk (held out)"
_CELL = re.compile(r"^(?P<fail>[\d.]+) \((?P<d>[+-]?[\d.]+) \[(?P<lo>[+-]?[\d.]+), (?P<hi>[+-]?[\d.]+)\]\)$")

Failure = Tuple[float, Optional[Tuple[float, float, float]]]
"""(fail %, (Δ vs ``spread``, low, high) in points, or None for ``spread`` itself)."""


def table_rows(text: str) -> List[List[str]]:
    """The cells of every Markdown table row in ``text`` (separator rows left out)."""
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("|") and not set(line) <= set("|-: "):
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def pose_failures(text: str, row: str = POSE_ROW) -> Dict[str, Failure]:
    """``bare``, ``pixer`` (the default) and ``spread`` of the pose-quality summary's ``row``,
    and ``cases`` (its pair × detector × seed count, as (n, None))."""
    rows = table_rows(text)
    header = rows[0]
    found = [r for r in rows if r[0] == row]
    if not found:
        raise ValueError(f"{POSE}: no row {row!r}")
    out: Dict[str, Failure] = {"cases": (float(found[0][1]), None)}
    for name in ("bare", "pixer", "spread"):
        col = next(i for i, h in enumerate(header) if h.startswith(f"`{name}`"))
        cell = found[0][col]
        m = _CELL.match(cell)
        out[name] = ((float(m["fail"]), (float(m["d"]), float(m["lo"]), float(m["hi"]))) if m
                     else (float(cell), None))
    return out


def desk_ate(text: str) -> Tuple[int, float, float, int]:
    """Over the held-out desk rows of the count summary: (rows, geometric-mean ATE default /
    bare, the same for ``spread``, rows where the default's ATE is below ``spread``'s)."""
    rows = [r for r in table_rows(text) if r[0] == DESK]
    if not rows:
        raise ValueError(f"{COUNT}: no {DESK!r} rows")
    ates = [[float(v) for v in r[3].split("/")] for r in rows]
    geo = [math.exp(sum(math.log(a[k] / a[0]) for a in ates) / len(ates)) for k in (1, 2)]
    return len(rows), geo[0], geo[1], sum(a[1] < a[2] for a in ates)


def orb_cost(text: str) -> Dict[str, str]:
    """Median wrapped / bare ORB ``detectAndCompute`` ratios: ``default`` (``wrapped``) and,
    when benchmarked, ``spread`` (``wrapped-spread``); plus ``machine``."""
    out = {"machine": next((l.split(":", 1)[1].split(";")[0].strip() for l in text.splitlines()
                            if l.startswith("Machine:")), "?")}
    for key, variant in (("default", "wrapped"), ("spread", "wrapped-spread")):
        for r in table_rows(text):
            if r[0] == f"ORB {variant} / bare detectAndCompute" and "median" in r[1]:
                out[key] = r[1].split("/")[-1].replace("(median)", "").strip()
    return out


def _points(d: Tuple[float, float, float]) -> str:
    return f"{d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}]"


def claim(pose: Dict[str, Failure]) -> str:
    """Two sentences: what the grid does, what the learned ranking adds (with its interval)."""
    bare, pixer = pose["bare"][1], pose["pixer"][1]
    grid = ("Most of the gain comes from spreading the same count over a 32-px grid, which needs no "
            "learning" if bare[1] > 0 else "Spreading the same count over a 32-px grid (no learning) "
            "shows no clear gain")
    learned = ("its interval includes zero: no measured gain from the learning yet" if pixer[1] <= 0 <= pixer[2]
               else "fewer failures, the interval excludes zero" if pixer[2] < 0
               else "more failures, the interval excludes zero")
    return (f"{grid}: the bare detector's two-view poses fail {_points(bare)} points more often "
            f"than the no-learning `spread` control's. The learned ranking (the default) changes "
            f"failures by {_points(pixer)} points against `spread` — {learned}.")


def table(pose: Dict[str, Failure], desk: Tuple[int, float, float, int], cost: Dict[str, str]) -> str:
    n, geo_default, geo_spread, below = desk

    def fail(name: str) -> str:
        f, d = pose[name]
        return f"{f:.1f} %" + ("" if d is None else f" ({_points(d)})")

    rows = ["| | bare detector | default `wrap()` | `spread` (no learning) |", "|---|---|---|---|",
            f"| two-view pose failures, {pose['cases'][0]:.0f} pair × detector × seed cases "
            f"(Δ points vs `spread`, 95 % CI) | {fail('bare')} | "
            f"{fail('pixer')} | {fail('spread')} |",
            f"| VO ATE ÷ bare, held-out desk ({n} rows, geometric mean) | 1 | {geo_default:.2f} | "
            f"{geo_spread:.2f} |",
            f"| ORB `detectAndCompute` time ÷ bare (median; {cost['machine']}) | 1 | "
            f"{cost.get('default', 'n/a')} | {cost.get('spread', 'not benchmarked yet')} |"]
    return "\n".join(rows) + (f"\n\nDefault ATE below `spread`'s on {below} of the {n} desk rows. "
                              f"Sources: `{POSE}`, `{COUNT}`, `{BENCH}`.")


def generated(root: Path = ROOT) -> Dict[str, Callable[[], str]]:
    """Output path (relative to ``root``) → its text, from the result files."""
    read = lambda rel: (root / rel).read_text(encoding="utf-8")  # noqa: E731
    return {"results/readme_claim.md": lambda: claim(pose_failures(read(POSE))),
            "results/readme_table.md": lambda: table(pose_failures(read(POSE)), desk_ate(read(COUNT)),
                                                     orb_cost(read(BENCH)))}


if __name__ == "__main__":
    for path, make in generated().items():
        print(f"## {path}\n{make()}\n")
    sys.exit(0)
