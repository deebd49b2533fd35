"""Small reporting helpers shared by the tables, sweeps and CLIs: medians over seeds and
Markdown tables."""
from __future__ import annotations

import statistics
from typing import Any, Iterable, List, Mapping, Sequence


def median(values: Iterable[float]) -> float:
    """Median as float (NaN for no values)."""
    vals = [float(v) for v in values]
    return float(statistics.median(vals)) if vals else float("nan")


def median_of(runs: Iterable[Any], key: str) -> float:
    """Median of ``key`` over runs that are mappings (JSON summaries) or objects (results)."""
    return median(r[key] if isinstance(r, Mapping) else getattr(r, key) for r in runs)


def fmt(value: object) -> str:
    """Numbers as the tables print them: 3 decimals below 100, 1 above; others as str."""
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"
    return str(value)


def md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> List[str]:
    """Lines of a Markdown table (cells through :func:`fmt`)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return lines
