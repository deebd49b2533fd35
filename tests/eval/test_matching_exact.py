"""Exact matches on hand-made descriptors (issue #23): the cross-checked best-N by distance
and Lowe's ratio rule at its boundary. Descriptors are float32 points on a line (NORM_L2), so
every distance is a difference of small binary-exact numbers."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.eval.matching import crosscheck_best_n, ratio_test_match


def _des(values):
    return np.array([[v, 0.0] for v in values], np.float32)


# reference descriptors at 0, 10, 20, 30
REF = _des([0.0, 10.0, 20.0, 30.0])
# current: 0 → ref 1 (0.5), 1 → ref 0 (0.25), 2 → ref 2 (0.5), 3 → ref 3 (1.0),
# 4 (at 11) → ref 1 at 1.0, but ref 1's nearest current is 0 (0.5): not mutual → no match
CUR = _des([10.5, 0.25, 20.5, 31.0, 11.0])


def test_crosscheck_best_n_sorted_by_distance_then_query():
    """Mutual matches sorted by (distance, query): (1, 0) 0.25; (0, 1) 0.5; (2, 2) 0.5 (the tie
    goes to the lower query index); (3, 3) 1.0. Query 4 has no mutual match."""
    q, t = crosscheck_best_n(CUR, REF, cv2.NORM_L2, 0)
    assert q.dtype == np.int64 and t.dtype == np.int64
    assert q.tolist() == [1, 0, 2, 3] and t.tolist() == [0, 1, 2, 3]
    q, t = crosscheck_best_n(CUR, REF, cv2.NORM_L2, 3)
    assert q.tolist() == [1, 0, 2] and t.tolist() == [0, 1, 2]
    q, t = crosscheck_best_n(CUR, REF, cv2.NORM_L2, 1)
    assert q.tolist() == [1] and t.tolist() == [0]
    # best_n above the number of matches: all 4 (fewer than asked)
    q, _ = crosscheck_best_n(CUR, REF, cv2.NORM_L2, 10)
    assert q.tolist() == [1, 0, 2, 3]


def test_crosscheck_best_n_degenerate():
    for a, b in ((None, REF), (CUR, None), (CUR[:0], REF), (CUR, REF[:0])):
        q, t = crosscheck_best_n(a, b, cv2.NORM_L2, 5)
        assert q.tolist() == [] and t.tolist() == [] and q.dtype == np.int64


def test_ratio_test_boundary_is_strict():
    """Reference at 0 and 10; ratio 0.25. Current at 2: distances 2 and 8, 2 < 0.25·8 = 2 is
    false → rejected (the boundary). At 1.875: 1.875 < 0.25·8.125 = 2.03125 → kept (→ ref 0).
    At 8.125: 1.875 to ref 1, 8.125 to ref 0 → kept (→ ref 1). At 5: 5 vs 5 → rejected."""
    ref = _des([0.0, 10.0])
    cur = _des([2.0, 1.875, 8.125, 5.0])
    m = cv2.BFMatcher(cv2.NORM_L2)
    q, t = ratio_test_match(m, cur, ref, 0.25)
    assert q.tolist() == [1, 2] and t.tolist() == [0, 1]
    # ratio 1.0 keeps all but the exact tie (5 vs 5)
    q, t = ratio_test_match(m, cur, ref, 1.0)
    assert q.tolist() == [0, 1, 2] and t.tolist() == [0, 0, 1]


def test_ratio_test_orders_exact():
    """Reference 0, 10; current 3 (ratio 3/7), 9 (1/9), 1 (1/9), 4.5 (4.5/5.5).
    ratio 0.9 keeps all four. distance order: by ratio, ties in match order: 1 (1/9), 2 (1/9),
    0 (3/7), 3 (9/11). featureness order: by min(score_cur, score_ref), best first, stable."""
    ref = _des([0.0, 10.0])
    cur = _des([3.0, 9.0, 1.0, 4.5])
    m = cv2.BFMatcher(cv2.NORM_L2)
    q, t = ratio_test_match(m, cur, ref, 0.9)
    assert q.tolist() == [0, 1, 2, 3] and t.tolist() == [0, 1, 0, 0]
    q, t = ratio_test_match(m, cur, ref, 0.9, "distance")
    assert q.tolist() == [1, 2, 0, 3] and t.tolist() == [1, 0, 0, 0]
    # scores: cur 0.9, 0.2, 0.6, 0.8; ref 0.5 (ref 0), 0.95 (ref 1) →
    # min per match: q0 0.5, q1 0.2, q2 0.5, q3 0.5 → 0, 2, 3 (ties stable), then 1
    sc, sr = np.array([0.9, 0.2, 0.6, 0.8]), np.array([0.5, 0.95])
    q, t = ratio_test_match(m, cur, ref, 0.9, "featureness", sc, sr)
    assert q.tolist() == [0, 2, 3, 1] and t.tolist() == [0, 0, 0, 1]
    with pytest.raises(ValueError):
        ratio_test_match(m, cur, ref, 0.9, "featureness", sc)
