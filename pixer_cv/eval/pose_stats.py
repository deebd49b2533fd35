"""Two-view pose errors and the paired statistics of ``pixer-cv pose-quality`` (issue #34).

Errors are measured against ground truth in the pose core's convention (:mod:`pixer_cv.eval.core`:
``X_ref = R · X_cur + t``, the current camera in the reference one):

* rotation error — the angle of ``R_estᵀ · R_gt``;
* translation-direction error — the angle between the estimated and the true unit translation
  (0–180°: a monocular pose knows the direction, not the length);
* a pair's **pose error** — max(rotation, translation-direction), the SuperGlue / LightGlue
  convention, summarised by the pose AUC at 5°/10°/20° (:func:`pose_auc`).

**Failure** (declared once, not tuned to rows): a pair fails when no pose is found (fewer than
5 correspondences, no essential matrix, or fewer than the VO's 5 inliers) or its pose error
exceeds :data:`FAILURE_DEG` = 10°. Why 10°: a frame-to-frame VO composes each step's direction,
so a step whose direction is 10° off moves the trajectory sideways by sin 10° ≈ 17 % of that
step — one such frame costs as much ATE as the typical 1–2 % drift of a whole good run, which is
why a few failed frames decide a trajectory's ATE. Rotation errors are ~0.1° on the sequences
here, so in practice the failures are translation failures.

Paired statistics, selection A against B on the same pairs: a **sign test** on per-pair errors
(two-sided binomial, ties dropped) and a **cluster bootstrap** interval of the failure-rate
difference, resampling frame pairs (a pair's cases — its detectors and seeds — stay together,
so cases that share images are not counted as independent).

**Primary paired statistic** (issue #40, declared in ``results/pose_quality_budgets/DECLARED.md``):
the mean per-case difference of :func:`log_error` = log(pose error in degrees + 0.5), A minus B
— the whole error, not a 0/1 cut (a pair without a pose counts as 180°) — with the same cluster
bootstrap. The **power line** (:func:`resolvable_reduction`): the smallest failure-rate
reduction, relative to B's rate, that the run detects with 80 % power at two-sided 5 %, from
the clusters' spread (:func:`cluster_se`).
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

FAILURE_DEG = 10.0
"""A pair fails when its pose error exceeds this (degrees), or when it has no pose."""

NO_POSE_DEG = 180.0
"""The error recorded for a pair without a pose (the largest possible: it counts as failed and
sits at the top of every CDF)."""

AUC_DEG = (5.0, 10.0, 20.0)
"""Thresholds of the pose AUC (SuperGlue / LightGlue), and of the failure differences reported
beside the primary statistic."""

LOG_OFFSET_DEG = 0.5
"""The offset of :func:`log_error`: errors well below it (all good poses) count alike."""

Z_ALPHA, Z_POWER = 1.959963984540054, 0.8416212335729143
"""Normal quantiles of the power line: two-sided 5 % (z at 0.975) and 80 % power (z at 0.80)."""


def as_4x4(T: np.ndarray) -> np.ndarray:
    """A (3, 4) or (4, 4) pose as (4, 4) float64 (ValueError for any other shape)."""
    T = np.asarray(T, np.float64)
    if T.shape == (3, 4):
        T = np.vstack([T, [0.0, 0.0, 0.0, 1.0]])
    if T.shape != (4, 4):
        raise ValueError(f"pose must be 3x4 or 4x4, got {T.shape}")
    return T


def gt_relative_pose(T_wc_ref: np.ndarray, T_wc_cur: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3,) unit) with ``X_ref = R · X_cur + t`` from two camera-to-world poses.

    Raises:
        ValueError: the two camera centres coincide (no translation direction).
    """
    T = np.linalg.inv(as_4x4(T_wc_ref)) @ as_4x4(T_wc_cur)
    t = T[:3, 3]
    norm = float(np.linalg.norm(t))
    if norm < 1e-12:
        raise ValueError("the two poses have the same camera centre: no translation direction")
    return T[:3, :3].copy(), t / norm


def rotation_error_deg(R_est: np.ndarray, R_gt: np.ndarray) -> float:
    """Angle (degrees, 0–180) of the rotation ``R_estᵀ · R_gt``."""
    c = (float(np.trace(np.asarray(R_est, np.float64).T @ np.asarray(R_gt, np.float64))) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def direction_error_deg(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """Angle (degrees, 0–180) between two translation vectors (any lengths > 0)."""
    a, b = np.asarray(t_est, np.float64).reshape(3), np.asarray(t_gt, np.float64).reshape(3)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na < 1e-12 or nb < 1e-12:
        raise ValueError("a translation of length 0 has no direction")
    c = float(a @ b) / (na * nb)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def pose_auc(errors: Sequence[float], thresholds: Sequence[float] = AUC_DEG) -> Dict[float, float]:
    """Area under the recall-vs-error curve up to each threshold, divided by it (in [0, 1]).

    The recall curve runs through (0, 0) and (e_k, k/n) for the sorted errors e_1 ≤ … ≤ e_n,
    linearly between them (the SuperGlue convention), and is held at its last value below the
    threshold up to the threshold. No errors → 0.
    """
    e = np.sort(np.asarray(errors, np.float64).reshape(-1))
    n = len(e)
    out: Dict[float, float] = {}
    for thr in thresholds:
        thr = float(thr)
        if thr <= 0:
            raise ValueError(f"AUC thresholds must be > 0, got {thr}")
        if n == 0:
            out[thr] = 0.0
            continue
        last = int(np.searchsorted(e, thr, side="left"))  # errors strictly below thr
        xs = np.r_[0.0, e[:last], thr]
        ys = np.r_[0.0, np.arange(1, last + 1) / n, last / n]
        out[thr] = float(np.sum((xs[1:] - xs[:-1]) * (ys[1:] + ys[:-1]) / 2.0) / thr)
    return out


def failed(errors: np.ndarray, threshold: float = FAILURE_DEG) -> np.ndarray:
    """Bool array: which pose errors are failures (> ``threshold``; no pose is 180°)."""
    return np.asarray(errors, np.float64) > float(threshold)


def sign_test(a: Sequence[float], b: Sequence[float]) -> Dict[str, float]:
    """Paired sign test of A against B (lower is better): ``wins`` (A < B), ``losses``, ``ties``
    and the two-sided binomial p-value of wins among the untied pairs (1.0 when all tie)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired samples differ in shape: {a.shape} vs {b.shape}")
    wins, losses = int(np.sum(a < b)), int(np.sum(a > b))
    n = wins + losses
    if n == 0:
        p = 1.0
    else:
        k = min(wins, losses)
        tail = sum(math.comb(n, i) for i in range(k + 1)) / (1 << n)  # exact ints: no overflow at large n
        p = min(1.0, 2.0 * tail)
    return {"wins": wins, "losses": losses, "ties": int(a.size - n), "p": float(p)}


def cluster_bootstrap(sums: Sequence[float], counts: Sequence[float], *, n_boot: int = 2000,
                      seed: int = 0, level: float = 0.95) -> Tuple[float, float, float]:
    """(mean, low, high): the mean of a per-case quantity and its percentile bootstrap interval,
    resampling clusters.

    Args:
        sums: (C,) the quantity summed over each cluster's cases (e.g. failures of A minus B).
        counts: (C,) each cluster's number of cases (> 0).
        n_boot: bootstrap resamples (>= 1); seed: their generator's seed (the interval is
            reproducible).
        level: interval coverage, strictly between 0 and 1.

    Edge cases, each by an explicit check: no cluster at all is a ValueError (there is no
    mean); one cluster gives ``(mean, mean, mean)`` — every resample of one cluster is that
    cluster, so the interval is the point itself, zero width (nothing is drawn; the callers
    report their ``clusters`` count beside it, and :func:`cluster_se` is NaN there).

    Raises:
        ValueError: unequal, non-1-D or empty ``sums`` / ``counts``; a count <= 0; ``n_boot``
            < 1; ``level`` not in (0, 1).
    """
    s, c = np.asarray(sums, np.float64), np.asarray(counts, np.float64)
    if s.shape != c.shape or s.ndim != 1 or len(s) == 0:
        raise ValueError("sums and counts must be equal-length, non-empty 1-D sequences")
    if np.any(c <= 0):
        raise ValueError("every cluster needs at least one case")
    if int(n_boot) < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level must be strictly between 0 and 1, got {level}")
    mean = float(s.sum() / c.sum())
    if len(s) == 1:
        return mean, mean, mean
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(s), size=(int(n_boot), len(s)))
    stats = s[draws].sum(axis=1) / c[draws].sum(axis=1)
    alpha = (1.0 - float(level)) / 2.0
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return mean, float(lo), float(hi)


def log_error(errors: np.ndarray) -> np.ndarray:
    """log(error + :data:`LOG_OFFSET_DEG`) of pose errors in degrees (float64, same shape)."""
    e = np.asarray(errors, np.float64)
    if np.any(e < 0) or np.any(~np.isfinite(e)):
        raise ValueError("pose errors must be finite and >= 0 degrees")
    return np.log(e + LOG_OFFSET_DEG)


def cluster_se(sums: Sequence[float], counts: Sequence[float]) -> float:
    """Cluster-robust standard error of the ratio mean Σsums / Σcounts (the linearised
    estimator): sqrt(C / (C − 1) · Σ_c (s_c − m·n_c)²) / Σ_c n_c, with m the mean and C the
    clusters; NaN with fewer than 2 clusters."""
    s, c = np.asarray(sums, np.float64), np.asarray(counts, np.float64)
    if s.shape != c.shape or s.ndim != 1 or len(s) == 0 or np.any(c <= 0):
        raise ValueError("sums and counts must be equal-length, non-empty 1-D sequences with counts > 0")
    k = len(s)
    if k < 2:
        return float("nan")
    m = s.sum() / c.sum()
    return float(math.sqrt(k / (k - 1) * float(np.sum((s - m * c) ** 2))) / c.sum())


def resolvable_reduction(sums: Sequence[float], counts: Sequence[float],
                         reference_rate: float) -> Dict[str, float]:
    """The power line of a paired failure difference (per-cluster ``sums`` of A − B failures
    over ``counts`` cases): ``mde`` = (z₀.₉₇₅ + z₀.₈₀) · :func:`cluster_se`, the smallest
    absolute difference detected with 80 % power at two-sided 5 %, and ``relative`` = mde /
    ``reference_rate`` (inf when the reference never fails; NaN below 2 clusters)."""
    mde = (Z_ALPHA + Z_POWER) * cluster_se(sums, counts)
    rate = float(reference_rate)
    rel = mde / rate if rate > 0 else float("inf")
    return {"mde": float(mde), "relative": float(rel) if math.isfinite(mde) else float("nan")}


def summarise(errors: np.ndarray, rot: Optional[np.ndarray] = None,
              threshold: float = FAILURE_DEG) -> Dict[str, object]:
    """Summary of one selection's pose errors ((pairs, seeds) array of max(rot, dir), degrees):
    median, p90, AUC at :data:`AUC_DEG`, failure rate over all cases."""
    e = np.asarray(errors, np.float64).reshape(-1)
    out: Dict[str, object] = {
        "cases": int(e.size),
        "median_deg": float(np.median(e)) if e.size else float("nan"),
        "p90_deg": float(np.quantile(e, 0.9)) if e.size else float("nan"),
        "failure_rate": float(failed(e, threshold).mean()) if e.size else float("nan"),
        "auc": {f"{k:g}": v for k, v in pose_auc(e).items()},
    }
    if rot is not None:
        r = np.asarray(rot, np.float64).reshape(-1)
        out["median_rot_deg"] = float(np.median(r)) if r.size else float("nan")
    return out
