"""Summaries and paired differences of ``pixer-cv hpatches`` rows (one row = one sequence ×
detector, :func:`pixer_cv.eval.hpatches.evaluate_sequence` plus ``"detector"``).

A summary averages over pairs (every pair weighs the same, whatever its sequence): MMA@t, the
fraction of pairs whose corner error is ≤ t, repeatability, matches per pair and keypoints per
image. The paired difference of a selection against :data:`REFERENCE` (``spread``) is the mean
over pairs of its per-pair value minus the reference's on the same pair, with a 95 % cluster
bootstrap interval that resamples **sequences** (a sequence's pairs and detectors stay
together: they share images) — only with at least :data:`MIN_CLUSTERS` sequences: resampling
one sequence returns it unchanged (a zero-width "interval") and two give at most three
distinct resamples, so below that the interval is ``None`` beside the sequence count.
Groups: ``viewpoint`` (``v_*``), ``illumination`` (``i_*``), ``all``.

A summary also holds the **corner-error AUC** at 1/3/5 px (:func:`corner_auc`): the pooled
pairs' corner errors (no estimate = ∞), the area under their recall-vs-error curve from 0 to
t divided by t — the homography AUC LightGlue reports (docs/evaluation.md says how the two
differ: the last segment, the corners, the resolution).

No "all" repeats its only member: the ``all`` group is there only when both kinds are (with
one kind, that kind's group is the pooled result), and the pooled-over-detectors ``all`` only
with more than one detector — in the JSON and so in the report and the plots.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Sequence

import numpy as np

from .hpatches import HOMOGRAPHY_PX, MMA_PX
from .pose_stats import cluster_bootstrap

REFERENCE = "spread"
"""The selection every other one is paired against (the strongest no-learning control)."""
PAIRED_PX = 3
"""The threshold (px) of the paired MMA and homography-accuracy differences."""
PAIRED = ("mma", "homography", "repeatability")
"""The per-pair quantities paired against :data:`REFERENCE` (MMA and homography at :data:`PAIRED_PX`)."""
GROUPS = ("viewpoint", "illumination", "all")
MIN_CLUSTERS = 3
"""The fewest sequences (bootstrap clusters) a paired difference gets an interval with."""


def corner_auc(errors: Sequence[float], thresholds: Sequence[float] = HOMOGRAPHY_PX) -> Dict[str, float]:
    """``{f"{t:g}": AUC@t}``: the area under the cumulative error curve from 0 to t, divided
    by t (in [0, 1]), for each threshold t (px, > 0, finite) — LightGlue's construction (as
    glue-factory reports HPatches homography AUC, and :func:`pixer_cv.eval.pose_stats.pose_auc`).

    The curve: the N errors sorted, through (0, 0) and (e_k, k/N) for the errors strictly
    below t, joined by straight segments (the trapezoid rule), then held flat at its last
    value up to t. An error exactly at t (or above) adds nothing below t; ties are zero-width
    steps. ``math.inf`` is a failure (never below t): all failures give 0, all errors 0 give 1,
    no errors give 0.

    Raises:
        ValueError: a NaN or negative error; a threshold that is not a finite number > 0.
    """
    e = np.sort(np.asarray(errors, np.float64).reshape(-1))
    if np.any(np.isnan(e)) or np.any(e < 0):
        raise ValueError("corner errors must be >= 0 (inf for a failure), not NaN")
    n = len(e)
    out: Dict[str, float] = {}
    for thr in thresholds:
        t = float(thr)
        if not (t > 0 and math.isfinite(t)):
            raise ValueError(f"AUC thresholds must be finite and > 0, got {thr}")
        if n == 0:
            out[f"{t:g}"] = 0.0
            continue
        last = int(np.searchsorted(e, t, side="left"))  # the errors strictly below t
        xs = np.r_[0.0, e[:last], t]
        ys = np.r_[0.0, np.arange(1, last + 1, dtype=np.float64) / n, last / n]
        out[f"{t:g}"] = float(np.sum((xs[1:] - xs[:-1]) * (ys[1:] + ys[:-1])) / 2.0 / t)
    return out


def pair_values(records: Sequence[Dict[str, Any]], matcher: str) -> Dict[str, np.ndarray]:
    """Per-pair arrays of one selection's ``records`` (:func:`~pixer_cv.eval.hpatches.pair_metrics`
    results) under ``matcher``: ``mma`` (P, 10) float64 (0 without matches), ``homography``
    (P, 3) float64 0/1 (corner error ≤ 1, 3, 5 px; no estimate = 0), ``repeatability`` (P,),
    ``matches`` (P,), ``keypoints`` (P,) (mean of the two images), ``corner_error`` (P,) px
    (∞ without an estimate)."""
    m = [r["matchers"][matcher] for r in records]
    matches = np.array([x["matches"] for x in m], np.float64)
    correct = np.array([x["correct"] for x in m], np.float64).reshape(len(m), len(MMA_PX))
    err = np.array([np.inf if x["corner_error"] is None else x["corner_error"] for x in m], np.float64)
    return {"mma": correct / np.maximum(matches, 1.0)[:, None],
            "homography": (err[:, None] <= np.array(HOMOGRAPHY_PX, np.float64)[None]).astype(np.float64),
            "repeatability": np.array([r["repeatability"] for r in records], np.float64),
            "matches": matches,
            "keypoints": np.array([np.mean(r["keypoints"]) for r in records], np.float64),
            "corner_error": err}


def _paired_value(values: Dict[str, np.ndarray], key: str) -> np.ndarray:
    if key == "repeatability":
        return values[key]
    thresholds = MMA_PX if key == "mma" else HOMOGRAPHY_PX
    return values[key][:, list(thresholds).index(PAIRED_PX)]


def summarise(rows: Sequence[Dict[str, Any]], matcher: str, selection: str) -> Dict[str, Any]:
    """One selection pooled over ``rows``' pairs (see the module docstring; JSON-ready)."""
    vals = [pair_values(r["per_pair"][selection], matcher) for r in rows]
    if not vals:
        raise ValueError("no rows to summarise")
    cat = {k: np.concatenate([v[k] for v in vals]) for k in vals[0]}
    mean = {k: np.mean(v, axis=0) for k, v in cat.items() if k != "corner_error"}
    return {"pairs": len(cat["matches"]), "sequences": len({r["sequence"] for r in rows}),
            "keypoints": float(mean["keypoints"]), "matches": float(mean["matches"]),
            "mma": {f"{t:g}": float(v) for t, v in zip(MMA_PX, mean["mma"])},
            "homography": {f"{t:g}": float(v) for t, v in zip(HOMOGRAPHY_PX, mean["homography"])},
            "homography_auc": corner_auc(cat["corner_error"]),
            "repeatability": float(mean["repeatability"])}


def paired(rows: Sequence[Dict[str, Any]], matcher: str, selection: str, reference: str = REFERENCE,
           n_boot: int = 2000) -> Dict[str, Dict[str, Any]]:
    """``{quantity: {"diff", "interval": [lo, hi] or None, "pairs", "sequences", "clusters"}}`` for
    :data:`PAIRED`: ``selection`` minus ``reference`` per pair, clusters = sequences; the
    interval is None with fewer than :data:`MIN_CLUSTERS` sequences (no bootstrap is drawn)."""
    sums: Dict[str, Dict[str, float]] = {k: {} for k in PAIRED}
    counts: Dict[str, int] = {}
    for r in rows:
        a = pair_values(r["per_pair"][selection], matcher)
        b = pair_values(r["per_pair"][reference], matcher)
        seq = str(r["sequence"])
        counts[seq] = counts.get(seq, 0) + len(a["matches"])
        for k in PAIRED:
            sums[k][seq] = sums[k].get(seq, 0.0) + float(np.sum(_paired_value(a, k) - _paired_value(b, k)))
    keys = sorted(s for s, c in counts.items() if c > 0)
    if not keys:
        raise ValueError(f"no pairs to compare {selection!r} with {reference!r}")
    out: Dict[str, Dict[str, Any]] = {}
    n = int(sum(counts[s] for s in keys))
    for k in PAIRED:
        if len(keys) >= MIN_CLUSTERS:
            mean, lo, hi = cluster_bootstrap([sums[k][s] for s in keys], [counts[s] for s in keys], n_boot=n_boot)
            interval: Any = [lo, hi]
        else:
            mean, interval = float(sum(sums[k][s] for s in keys) / n), None
        out[k] = {"diff": mean, "interval": interval, "pairs": n, "sequences": len(keys), "clusters": len(keys)}
    return out


def _in_group(row: Dict[str, Any], group: str) -> bool:
    return group == "all" or row["kind"] == group


def aggregate(rows: Sequence[Dict[str, Any]], matchers: Sequence[str], n_boot: int = 2000) -> Dict[str, Any]:
    """Everything the report prints, JSON-ready:

    ``{"summary": {group: {detector or "all": {matcher: {selection: summarise}}}}, "vs_spread":
    {same keys: {selection: paired}}, "by_sequence": {sequence: {detector: {matcher: {selection:
    summarise}}}}}``; groups without a sequence are left out, and so is an ``all`` that would
    equal its single member (the group ``all`` with one kind, the detector ``all`` with one detector).
    """
    if not rows:
        raise ValueError("no HPatches rows to aggregate")
    selections = list(rows[0]["selections"])
    dets: List[str] = list(dict.fromkeys(r["detector"] for r in rows))
    summary: Dict[str, Any] = {}
    vs: Dict[str, Any] = {}
    kinds = [g for g in GROUPS if g != "all" and any(r["kind"] == g for r in rows)]
    for group in kinds + (["all"] if len(kinds) > 1 else []):
        g_rows = [r for r in rows if _in_group(r, group)]
        summary[group], vs[group] = {}, {}
        for det in dets + (["all"] if len(dets) > 1 else []):
            d_rows = g_rows if det == "all" else [r for r in g_rows if r["detector"] == det]
            if not d_rows:
                continue
            summary[group][det] = {m: {s: summarise(d_rows, m, s) for s in selections} for m in matchers}
            vs[group][det] = {m: {s: paired(d_rows, m, s, n_boot=n_boot) for s in selections if s != REFERENCE}
                              for m in matchers}
    by_seq: Dict[str, Any] = {}
    for r in rows:
        by_seq.setdefault(r["sequence"], {})[r["detector"]] = {
            m: {s: summarise([r], m, s) for s in selections} for m in matchers}
    return {"summary": summary, "vs_spread": vs, "by_sequence": by_seq}
