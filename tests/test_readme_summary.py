"""scripts/readme_summary.py: the README's generated lines from result files (exact values)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("readme_summary", ROOT / "scripts" / "readme_summary.py")
rs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rs)

BENCH = """Machine: Some CPU, 2 cores; 2026-12-16

| ratio | value | target |
|---|---|---|
| ORB wrapped / bare detectAndCompute | 1.28 (min) / 1.29 (median) | ≤ 1.25 |
| ORB wrapped-spread / bare detectAndCompute | 1.32 (min) / 1.33 (median) |  |
| ORB pixer-half / bare detectAndCompute | 1.01 (min) / 1.11 (median) |  |
"""


def test_orb_cost_median_and_missing_variants():
    assert rs.orb_cost(BENCH) == {"machine": "Some CPU, 2 cores", "default": "1.29", "spread": "1.33"}
    assert rs.orb_cost("no table") == {"machine": "?"}


def test_table_exact():
    assert rs.table({"machine": "M", "default": "1.29", "pixer": "2.15"}) == (
        "| ORB-2000 `detectAndCompute`, 1241×376 | bare | default `wrap(det)` | 32-px `spread` | `policy=\"pixer\"` |\n"
        "|---|---|---|---|---|\n"
        "| time ÷ bare (median; M) | 1 | 1.29 | n/a | 2.15 |\n\n"
        "Source: `benchmarks/results/x86_64-avx2.md` (`bash benchmarks/run.sh`).")


def _cell(choice, learned):
    return {"rule_choice": choice, "candidates": {choice: {"learned": learned}} if learned is not None else {}}


def test_claim_branches():
    choice = {"one_default": "autogrid32", "one_default_sentence": "S.",
              "cells": {"full/ransac": _cell("spread", None), "300/ransac": _cell("autogrid", None),
                        "600/usac": {"missing": ["desk"]}}}
    assert rs.claim(choice, "**8 of 8 rows fine.**") == (
        "The declared rule chose a no-learning spread in every one of the 2 budget × estimator cells run "
        "(autogrid, spread). S. Default: `autogrid32`. Client code: 8 of 8 rows fine.")
    choice["cells"]["150/usac"] = _cell("pixer", True)
    assert rs.claim(choice, "x").startswith("The declared rule chose a learned ranking in 1 of the 3 cells run.")


def test_the_shipped_results_parse():
    """The repository's own result files give both outputs (what build_docs.py writes)."""
    out = {k: make() for k, make in rs.generated(ROOT).items()}
    assert set(out) == {"results/readme_claim.md", "results/readme_table.md"}
    for rel, text in out.items():
        assert (ROOT / rel).read_text(encoding="utf-8") == text + "\n"
