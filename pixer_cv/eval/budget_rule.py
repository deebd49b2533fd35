"""The declared choice rule of the budget comparison (issues #40, #46;
``results/pose_quality_budgets/DECLARED.md`` and ``DECLARED_46.md``), as code over plain tables.

Per budget × estimator:

1. :func:`best_control` — the best no-learning control C: of :data:`CONTROLS` the lowest primary
   statistic (mean Δ log(error + 0.5°) vs ``spread``) on the **training rows only** (ties: the
   order of :data:`CONTROLS`); ``spread``'s own statistic is 0.
2. :func:`choose` — the candidate X with the lowest pooled statistic vs C (ties: the order
   given). X is the choice only if its statistic is below 0, no dev row of X is worse than C
   beyond its interval (a lower bound > 0) and its count rows are within the no-harm bar
   (``None``: not measured, which does not pass). Otherwise the choice is C — **no
   fall-through** to the next-ranked candidate. When X passes but its interval includes 0, the
   cheaper of X and C by measured ms a frame is the choice (a cost not measured: C, which
   needs nothing more).
3. :func:`one_default` — whether the cells' choices name one policy, or one policy equal to
   every cell's choice on every case of that cell.

A statistic is ``{"mean": float, "interval": [lo, hi]}`` (what
:func:`~pixer_cv.eval.pose_quality.paired_vs` gives as ``log_error_diff``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Sequence, Tuple

CONTROLS: Tuple[str, ...] = ("spread", "ssc", "quadtree", "autogrid")
"""The no-learning controls the best one is chosen from (DECLARED.md), in tie order."""

Stat = Mapping[str, object]
"""``{"mean": float, "interval": [lo, hi]}``."""


def _mean(stat: Stat) -> float:
    return float(stat["mean"])  # type: ignore[arg-type]


def _interval(stat: Stat) -> Tuple[float, float]:
    lo, hi = stat["interval"]  # type: ignore[misc]
    lo, hi = float(lo), float(hi)
    if not lo <= hi:
        raise ValueError(f"an interval needs lo ≤ hi, got [{lo}, {hi}]")
    return lo, hi


def best_control(training: Mapping[str, float], controls: Sequence[str] = CONTROLS) -> str:
    """The control with the lowest training statistic vs ``spread`` (ties: ``controls``' order).

    Args:
        training: control name → its pooled training statistic vs ``spread`` (``spread``
            itself may be left out: it is 0). Every other control must be present.
    """
    if not controls:
        raise ValueError("best_control needs at least one control")
    scores = {}
    for c in controls:
        if c == "spread":
            scores[c] = float(training.get(c, 0.0))
        elif c not in training:
            raise ValueError(f"control {c!r} has no training statistic")
        else:
            scores[c] = float(training[c])
    return min(controls, key=lambda c: (scores[c], list(controls).index(c)))


@dataclass(frozen=True)
class Evidence:
    """One candidate against the best control C.

    Attributes:
        pooled: the statistic vs C pooled over training + dev rows.
        dev: dev sequence → the statistic vs C on that sequence's rows.
        count_rows_ok: whether its count rows are within the no-harm bar; None = not measured.
    """

    pooled: Stat
    dev: Mapping[str, Stat] = field(default_factory=dict)
    count_rows_ok: Optional[bool] = None


@dataclass(frozen=True)
class Decision:
    """The rule's answer: ``choice`` (C or a candidate), ``top`` (the lowest candidate, or
    None without candidates) and ``reason`` (one sentence)."""

    choice: str
    top: Optional[str]
    reason: str


def choose(control: str, candidates: Mapping[str, Evidence],
           cost_ms: Optional[Mapping[str, float]] = None) -> Decision:
    """The rule's choice between the best control ``control`` and ``candidates`` (module
    docstring, step 2). ``cost_ms``: name → measured ms a frame (may lack names)."""
    if control in candidates:
        raise ValueError(f"the control {control!r} cannot also be a candidate")
    if not candidates:
        return Decision(control, None, f"no candidate: {control}")
    names = list(candidates)
    top = min(names, key=lambda n: (_mean(candidates[n].pooled), names.index(n)))
    ev = candidates[top]
    mean = _mean(ev.pooled)
    lo, hi = _interval(ev.pooled)
    if not mean < 0:
        return Decision(control, top, f"the lowest candidate, {top}, is not below {control} "
                                      f"({mean:+.3f}): {control}")
    harmed = sorted(s for s, st in ev.dev.items() if _interval(st)[0] > 0)
    if harmed:
        return Decision(control, top, f"{top} is worse than {control} beyond its interval on "
                                      f"{', '.join(harmed)}: {control} (no fall-through)")
    if ev.count_rows_ok is None:
        return Decision(control, top, f"{top}'s count rows were not run, so it cannot pass the "
                                      f"no-harm bar: {control} (no fall-through)")
    if not ev.count_rows_ok:
        return Decision(control, top, f"{top}'s count rows are outside the no-harm bar: "
                                      f"{control} (no fall-through)")
    if hi < 0:
        return Decision(top, top, f"{top} is below {control} ({mean:+.3f} [{lo:+.3f}, {hi:+.3f}]) "
                                  "and passes the provisos")
    costs = dict(cost_ms or {})
    if top not in costs or control not in costs:
        return Decision(control, top, f"{top}'s interval includes 0 and the costs are not both "
                                      f"measured: {control}")
    cheaper = top if float(costs[top]) < float(costs[control]) else control
    return Decision(cheaper, top, f"{top}'s interval includes 0 ([{lo:+.3f}, {hi:+.3f}]): the "
                                  f"cheaper, {cheaper} ({float(costs[top]):.1f} vs "
                                  f"{float(costs[control]):.1f} ms a frame)")


SERVE_MARGIN = 0.02
"""A candidate serves a cell when its pooled statistic vs the cell's choice has an upper bound
≤ this (DECLARED_46.md, amended step 5): not worse by more than a 2 % error difference."""

FALLBACK_CELL = "full/ransac"
"""When no candidate serves every budget, the default is this cell's choice: the client's count
with plain RANSAC, as both third-party VOs run."""


def serves(pooled: Stat, dev: Mapping[str, Stat], margin: float = SERVE_MARGIN) -> bool:
    """Whether a candidate serves one cell: its pooled statistic vs the cell's choice has an upper
    bound ≤ ``margin`` and no dev row is worse than the choice beyond its interval (lower > 0)."""
    return _interval(pooled)[1] <= margin and all(_interval(st)[0] <= 0 for st in dev.values())


def one_default(choices: Mapping[str, str],
                versus_choice: Optional[Mapping[str, Mapping[str, Evidence]]] = None,
                cost_ms: Optional[Mapping[str, float]] = None) -> Tuple[Optional[str], str]:
    """The one default (DECLARED_46.md, amended step 5).

    Args:
        choices: cell (e.g. ``"300/usac"``) → the rule's choice there.
        versus_choice: candidate → cell → its :class:`Evidence` against that cell's *choice*
            (a candidate that is the choice of a cell serves it without evidence).
        cost_ms: name → ms a frame (the cheaper of several serving candidates; unmeasured last,
            then by name).

    Returns:
        (the default or None when no cell was run, the sentence for the report).
    """
    if not choices:
        return None, "No cell was run: no default can be named."
    names = sorted(set(choices.values()))
    if len(names) == 1:
        return names[0], f"One default serves every cell run: {names[0]} is the choice in all {len(choices)}."
    versus_choice = versus_choice or {}
    serving = []
    for cand in sorted(versus_choice):
        cells = versus_choice[cand]
        if all(choices[c] == cand or (c in cells and serves(cells[c].pooled, cells[c].dev)) for c in choices):
            serving.append(cand)
    costs = dict(cost_ms or {})
    if serving:
        best = min(serving, key=lambda n: (n not in costs, float(costs.get(n, 0.0)), n))
        return best, (f"The choices differ ({', '.join(names)}); {best} serves every one of the {len(choices)} "
                      f"cells run (upper bound vs each cell's choice ≤ {SERVE_MARGIN:+.2f}, no dev row worse)"
                      + (f", the cheapest of {', '.join(serving)}" if len(serving) > 1 else "") + ": it is the default.")
    fallback = choices.get(FALLBACK_CELL)
    if fallback is None:
        return None, (f"The choices differ ({', '.join(names)}), no candidate serves every cell and the "
                      f"{FALLBACK_CELL} cell was not run: no default can be named.")
    unserved = sorted(c for c, ch in choices.items() if ch != fallback)
    return fallback, (f"The choices differ ({', '.join(names)}) and no candidate serves every cell: the default "
                      f"is the {FALLBACK_CELL} choice, {fallback}, which is not the choice at {', '.join(unserved)}.")


ATE_BAR = 1.10
"""The no-harm bar's ATE ratio to the bare detector (issue #21): at most 1.10 ×."""

RPE_BAR = 1.05
"""The no-harm bar's RPE-rotation ratio to the bare detector: at most 1.05 ×."""

BROKEN = 3.0
"""A seed is broken when its ATE exceeds 3 × that seed's bare ATE."""


def _median(values: Sequence[float]) -> float:
    """The median of a non-empty list (count_row_ok refuses empty rows first)."""
    v = sorted(float(x) for x in values)
    mid = len(v) // 2
    return v[mid] if len(v) % 2 else 0.5 * (v[mid - 1] + v[mid])


def count_row_ok(bare: Sequence[Mapping[str, float]], runs: Sequence[Mapping[str, float]]) -> bool:
    """Whether one count row (sequence × front-end × detector) is within the no-harm bar.

    Args:
        bare / runs: per seed ``{"rmse_m", "rpe_rot_deg", "short_frames"?}`` of the bare
            detector and of the selection, seed k paired with seed k.

    Within: median ATE ≤ :data:`ATE_BAR` × bare's, median RPE rotation ≤ :data:`RPE_BAR` ×
    bare's, no broken seed (ATE > :data:`BROKEN` × that seed's bare ATE) and no more frames short
    of matches than bare.
    """
    if len(bare) != len(runs) or not runs:
        raise ValueError(f"a count row pairs seed by seed: {len(bare)} bare vs {len(runs)} runs")
    ate = _median([r["rmse_m"] for r in runs]) / _median([r["rmse_m"] for r in bare])
    rot = _median([r["rpe_rot_deg"] for r in runs]) / _median([r["rpe_rot_deg"] for r in bare])
    broken = any(float(r["rmse_m"]) > BROKEN * float(b["rmse_m"]) for r, b in zip(runs, bare))
    short = sum(int(r.get("short_frames", 0)) for r in runs) > sum(int(b.get("short_frames", 0)) for b in bare)
    return ate <= ATE_BAR and rot <= RPE_BAR and not broken and not short
