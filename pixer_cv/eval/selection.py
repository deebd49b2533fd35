"""Equal-count keypoint selections: the controls every PIXER claim is measured against.

One implementation for the VO tables (:func:`pixer_cv.eval.vo.apply_control`) and the
match-quality analysis (:mod:`pixer_cv.eval.match_quality`):

* ``random`` — a uniform random subset;
* ``response`` — the top ``n`` by detector response;
* ``spread`` — the top ``n`` by detector response, spread round-robin over a grid
  (:func:`pixer_cv.policies.spread_select`): the strongest no-learning control.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..policies import spread_select

CONTROLS = ("random", "response", "spread")


def select(kind: str, points: np.ndarray, responses: np.ndarray, n: int,
           rng: Optional[np.random.Generator] = None, cell: int = 32) -> np.ndarray:
    """Indices (sorted ascending, int64) of ``n`` of the keypoints, chosen by ``kind``.

    Args:
        kind: one of :data:`CONTROLS`.
        points: (N, 2) float (x, y).
        responses: (N,) float detector responses (higher = stronger).
        n: how many to keep (all when ``n ≥ N``).
        rng: generator for ``random`` (required for it).
        cell: grid cell in pixels for ``spread``.
    """
    if kind not in CONTROLS:
        raise ValueError(f"unknown selection {kind!r}; choose from {CONTROLS}")
    m = len(points)
    n = max(int(n), 0)
    if n >= m:
        return np.arange(m, dtype=np.int64)
    resp = np.asarray(responses, np.float64).reshape(-1)
    if kind == "random":
        if rng is None:
            raise ValueError("the random selection needs a numpy Generator")
        return np.sort(rng.choice(m, size=n, replace=False)).astype(np.int64)
    if kind == "response":
        return np.sort(np.argsort(-resp, kind="stable")[:n]).astype(np.int64)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    return spread_select(pts, resp, n, int(cell)).astype(np.int64)
