"""The README's generated lines, computed from the result files (run by build_docs.py).

    python scripts/readme_summary.py      # print them; scripts/build_docs.py writes them

Sources (each written by the command its docs section names):

* ``results/pose_quality_budgets/choice.json`` — the declared budget comparison (issue #46):
  the one default the rule named and its sentence;
* ``results/client_patterns/report.md`` — the two client patterns with the default (its last line);
* ``BENCH`` (one CPU's file in benchmarks/results/) — ORB ``detectAndCompute`` time ÷ bare (median)
  for the default, the 32-px ``spread`` and ``policy="pixer"``.

Outputs: ``results/readme_claim.md`` (what the default is and why, from the rule) and
``results/readme_table.md`` (what wrapping costs), included by README.md.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Callable, Dict, List

ROOT = Path(__file__).resolve().parents[1]
CHOICE = "results/pose_quality_budgets/choice.json"
CLIENTS = "results/client_patterns/report.md"
BENCH = "benchmarks/results/x86_64-avx2.md"  # the CPU the README cites (one file per ISA)
VARIANTS = (("default", "wrapped"), ("spread", "wrapped-spread"), ("pixer", "pixer"))
"""README column → the benchmark variant of ``test_detect_and_compute``."""


def table_rows(text: str) -> List[List[str]]:
    """The cells of every Markdown table row in ``text`` (separator rows left out)."""
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("|") and not set(line) <= set("|-: "):
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def orb_cost(text: str) -> Dict[str, str]:
    """Median ORB ``detectAndCompute`` ratios to bare per README column (:data:`VARIANTS`, those
    benchmarked), plus ``machine``."""
    out = {"machine": next((line.split(":", 1)[1].split(";")[0].strip() for line in text.splitlines()
                            if line.startswith("Machine:")), "?")}
    for key, variant in VARIANTS:
        for r in table_rows(text):
            if r[0] == f"ORB {variant} / bare detectAndCompute" and "median" in r[1]:
                out[key] = r[1].split("/")[-1].replace("(median)", "").strip()
    return out


def claim(choice: Dict, clients_last_line: str) -> str:
    """What the default is, from the rule's answer, and the client-pattern line."""
    policy = choice.get("one_default")
    cells = choice.get("cells", {})
    run = [k for k, v in cells.items() if "missing" not in v]
    picks = sorted({v["rule_choice"] for k, v in cells.items() if "missing" not in v})
    learned = sorted({v["rule_choice"] for k, v in cells.items() if "missing" not in v
                      and v["candidates"].get(v["rule_choice"], {}).get("learned")})
    head = (f"The declared rule chose a no-learning spread in every one of the {len(run)} budget × estimator "
            f"cells run ({', '.join(picks)})" if not learned else
            f"The declared rule chose a learned ranking in {len(learned)} of the {len(run)} cells run")
    return (f"{head}. {choice.get('one_default_sentence', '')} "
            f"Default: `{policy}`. Client code: {clients_last_line.strip('* ')}").strip()


def table(cost: Dict[str, str]) -> str:
    rows = ["| ORB-2000 `detectAndCompute`, 1241×376 | bare | default `wrap(det)` | 32-px `spread` | `policy=\"pixer\"` |",
            "|---|---|---|---|---|",
            f"| time ÷ bare (median; {cost['machine']}) | 1 | {cost.get('default', 'n/a')} | "
            f"{cost.get('spread', 'n/a')} | {cost.get('pixer', 'n/a')} |"]
    return "\n".join(rows) + f"\n\nSource: `{BENCH}` (`bash benchmarks/run.sh`)."


def generated(root: Path = ROOT) -> Dict[str, Callable[[], str]]:
    """Output path (relative to ``root``) → its text, from the result files."""
    read = lambda rel: (root / rel).read_text(encoding="utf-8")  # noqa: E731

    def last_line(rel: str) -> str:
        lines = [ln for ln in read(rel).splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    return {"results/readme_claim.md": lambda: claim(json.loads(read(CHOICE)), last_line(CLIENTS)),
            "results/readme_table.md": lambda: table(orb_cost(read(BENCH)))}


if __name__ == "__main__":
    for path, make in generated().items():
        print(f"## {path}\n{make()}\n")
    sys.exit(0)
