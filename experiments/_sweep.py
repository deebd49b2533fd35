"""What the default-policy sweeps share: a row's bare and candidate runs, and the median."""
from __future__ import annotations

import functools
import time
from typing import Any, Dict, List, Tuple


def candidate_runs(seq: Any, det: str, options: Any, seeds: int,
                   candidates: Tuple[str, ...]) -> Dict[str, Any]:
    """``seeds`` VO runs of the bare ``det`` and of it wrapped with every candidate policy text
    (:func:`pixer_cv.eval.table.seed_runs`, front-end and settings from ``options``, a
    :class:`pixer_cv.eval.frontends.RunOptions`) → ``{"baseline": [summary, …], "pixer":
    {policy: [summary, …]}, "wall_s": seconds}``."""
    from pixer_cv.eval.table import default_make_detector, seed_runs

    t0 = time.perf_counter()
    base, _ = seed_runs(seq, det, default_make_detector, seeds, None, options, "baseline", False)
    out: Dict[str, Any] = {"baseline": [r.summary() for r in base], "pixer": {}}
    for pol in candidates:
        make = functools.partial(default_make_detector, policy=pol)
        runs, _ = seed_runs(seq, det, make, seeds, None, options, pol, True)
        out["pixer"][pol] = [r.summary() for r in runs]
    out["wall_s"] = time.perf_counter() - t0
    return out


def med(runs: List[Dict[str, Any]], key: str) -> float:
    """Median of ``key`` over run summaries."""
    from pixer_cv.eval.report import median_of

    return median_of(runs, key)
