"""The descriptor matcher of the VO and match-quality evaluations: kNN (k = 2) + Lowe's ratio
test, optionally ordered for PROSAC-style estimators."""
from __future__ import annotations

from typing import Optional, Tuple

import cv2
import numpy as np

ORDERS = ("none", "distance", "featureness")
"""Correspondence orders: as matched, by descriptor-distance ratio (best first), or by
``min(score_cur, score_ref)`` (best first; e.g. PIXER's S = P·(1 − U))."""


def ratio_test_match(matcher: cv2.DescriptorMatcher, des_cur: Optional[np.ndarray], des_ref: Optional[np.ndarray],
                     ratio: float = 0.8, order: str = "none",
                     score_cur: Optional[np.ndarray] = None,
                     score_ref: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Ratio-test matches of current → reference descriptors.

    Args:
        matcher: a ``cv2.DescriptorMatcher`` (e.g. ``cv2.BFMatcher(norm)``).
        des_cur, des_ref: (N, D) / (M, D) descriptors (None or too few → no matches).
        ratio: Lowe's threshold: keep when best < ratio · second best.
        order: one of :data:`ORDERS`; ``featureness`` needs both scores.
        score_cur, score_ref: (N,) / (M,) per-keypoint scores for ``featureness``.

    Returns:
        (K,) int64 current indices and (K,) int64 reference indices, in ``order``.
    """
    if order not in ORDERS:
        raise ValueError(f"unknown order {order!r}; choose from {ORDERS}")
    if des_cur is None or des_ref is None or len(des_cur) < 1 or len(des_ref) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pairs = matcher.knnMatch(des_cur, des_ref, k=2)
    passed = [
        (p[0].distance / max(p[1].distance, 1e-12), i, p[0])
        for i, p in enumerate(pairs)
        if len(p) == 2 and p[0].distance < ratio * p[1].distance
    ]
    if order == "distance":  # best (lowest) ratio first, ties in match order
        passed.sort(key=lambda item: item[:2])
    qi = np.fromiter((g[2].queryIdx for g in passed), dtype=np.int64, count=len(passed))
    ti = np.fromiter((g[2].trainIdx for g in passed), dtype=np.int64, count=len(passed))
    if order == "featureness" and len(qi):
        if score_cur is None or score_ref is None:
            raise ValueError("order='featureness' needs score_cur and score_ref")
        rank = np.argsort(-np.minimum(np.asarray(score_cur)[qi], np.asarray(score_ref)[ti]),
                          kind="stable")
        qi, ti = qi[rank], ti[rank]
    return qi, ti


def crosscheck_best_n(des_cur: Optional[np.ndarray], des_ref: Optional[np.ndarray], norm: int,
                      best_n: int = 0) -> "tuple[np.ndarray, np.ndarray]":
    """Brute-force matching with cross-check, sorted by descriptor distance, the best
    ``best_n`` kept (0 = all): how much client VO code matches (``BFMatcher(norm,
    crossCheck=True).match`` then ``sorted(...)[:N]``).

    Returns:
        (current indices, reference indices), each (M,) int64, best first; M ≤ ``best_n``.
    """
    empty = np.zeros(0, np.int64)
    if des_cur is None or des_ref is None or len(des_cur) == 0 or len(des_ref) == 0:
        return empty, empty.copy()
    matches = cv2.BFMatcher(int(norm), crossCheck=True).match(des_cur, des_ref)
    matches = sorted(matches, key=lambda m: (m.distance, m.queryIdx))
    if best_n > 0:
        matches = matches[: int(best_n)]
    q = np.fromiter((m.queryIdx for m in matches), np.int64, len(matches))
    t = np.fromiter((m.trainIdx for m in matches), np.int64, len(matches))
    return q, t
