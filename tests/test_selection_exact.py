"""Exact selection counts and picks: the policy's target, the grid selection, the veto, and the
equal-count controls of the evaluation (issue #23). Expected picks are worked out by hand."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.eval.controls import select
from pixer_cv.eval.controls import apply_control
from pixer_cv.policies import Spread, spread_select


# --------------------------------------------------------------------------- Spread.target
@pytest.mark.parametrize("n_bare, expect", [
    (7, 4),   # 3.5 → 4 (halves up; floor would give 3)
    (5, 3),   # 2.5 → 3 (halves up; Python's round() gives 2)
    (6, 3), (8, 4), (1, 1), (2, 1), (3, 2), (0, 0), (2001, 1001),
])
def test_spread_target_keep_half_rounds_halves_up(n_bare, expect):
    """target = floor(keep · n_bare + 0.5)."""
    assert Spread(keep=0.5).target(n_bare) == expect


def test_spread_target_other_fractions_counts_and_floor():
    # keep 0.25: 10 → 2.5 → 3; 6 → 1.5 → 2; 4 → 1; 1 → 0.25 → 0
    assert [Spread(keep=0.25).target(n) for n in (10, 6, 4, 1)] == [3, 2, 1, 0]
    assert Spread(keep=1.0).target(7) == 7
    # an absolute count: min(n, n_bare)
    assert [Spread(n=10).target(n) for n in (7, 10, 20)] == [7, 10, 10]
    # a floor: max(target, min(floor, n_bare)): 7 → max(4, 5) = 5; 3 → max(2, 3) = 3;
    # 20 → max(10, 5) = 10
    assert [Spread(keep=0.5, floor=5).target(n) for n in (7, 3, 20)] == [5, 3, 10]
    assert Spread(n=10, floor=12).target(20) == 12 and Spread(n=10, floor=12).target(11) == 11


# --------------------------------------------------------------------------- Spread.select
# Three 32-px cells: A (x < 32, y < 32) holds 0, 1, 2; B (x ≥ 32, y < 32) holds 3, 4;
# C (x < 32, y ≥ 32) holds 5, 6, 7. U = 0, so S = P.
PTS = np.array([[1, 1], [5, 5], [9, 9], [40, 2], [45, 6], [2, 40], [6, 45], [9, 50]], float)
PROB = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2])
ZERO = np.zeros(8)


def test_spread_select_takes_the_target_of_the_bare_count():
    """n_bare = 5 → target 3: round 0 takes each cell's best: 0 (A), 3 (B), 5 (C).
    n_bare = 7 → target 4: round 0 as above, then round 1's best: 1 (A's 0.8).
    n_bare = 3 → target 2: round 0 in score order: A's 0 (0.9), B's 3 (0.6).
    No n_bare: the 8 candidates → target 4, as for 7."""
    pol = Spread(keep=0.5, pool=2)
    assert pol.select(PTS, PROB, ZERO, ZERO, (64, 64), n_bare=5).tolist() == [0, 3, 5]
    assert pol.select(PTS, PROB, ZERO, ZERO, (64, 64), n_bare=7).tolist() == [0, 1, 3, 5]
    assert pol.select(PTS, PROB, ZERO, ZERO, (64, 64), n_bare=3).tolist() == [0, 3]
    assert pol.select(PTS, PROB, ZERO, ZERO, (64, 64)).tolist() == [0, 1, 3, 5]
    # the target reaches the candidates → None (keep all)
    assert Spread(keep=1.0).select(PTS, PROB, ZERO, ZERO, (64, 64)) is None


def test_spread_select_uses_s_with_uncertainty():
    """S = P·(1 − U): U = 0.9 on point 0 makes its S 0.09, so A's best is 1 (0.8)."""
    unc = ZERO.copy()
    unc[0] = 0.9
    assert Spread(keep=0.5, pool=1).select(PTS, PROB, unc, ZERO, (64, 64), n_bare=5).tolist() == [1, 3, 5]


def test_spread_veto_count_and_tie_order():
    """veto 0.25 of 8 = 2 lowest S (7 and 6) leave C with 5 only; keep 0.5 of 8 = 4:
    round 0: 0, 3, 5; round 1: A's 1 → [0, 1, 3, 5]. With a tie in the lowest S (6 and 7 both
    0.2) the lower *response* is vetoed first: responses 6 → 1.0, 7 → 2.0, veto 1/8 vetoes 6."""
    assert Spread(keep=0.5, pool=1, veto=0.25).select(PTS, PROB, ZERO, ZERO, (64, 64)).tolist() == [0, 1, 3, 5]
    prob = PROB.copy()
    prob[6] = 0.2
    resp = np.zeros(8)
    resp[6], resp[7] = 1.0, 2.0
    # keep 7/8 → target floor(7.5) = 7, veto ⌈0.125·8⌉ = 1: index 6 (tie on S, lower response)
    pol = Spread(keep=0.875, pool=1, veto=0.125)
    assert pol.select(PTS, prob, ZERO, resp, (64, 64)).tolist() == [0, 1, 2, 3, 4, 5, 7]


def test_spread_veto_count_is_not_inflated_by_rounding():
    """veto 0.28 of 25 is 7 (0.28·25 evaluates to 7.000000000000001 in floating point: 7, not
    8, are vetoed). 25 points: 17 in cell A (S 0.99 … 0.83), one, X (index 17, S 0.5), alone in
    cell B, 7 in cell C (S 0.07 … 0.01). keep 0.08 → target floor(2 + 0.5) = 2. Vetoing the 7
    lowest leaves A and X: round 0 → A's best (0) and X (17)."""
    pts = np.array([[1.0 + i, 1.0] for i in range(17)] + [[50.0, 1.0]]
                   + [[1.0 + i, 50.0] for i in range(7)])
    s = np.r_[0.99 - 0.01 * np.arange(17), 0.5, 0.07 - 0.01 * np.arange(7)]
    z = np.zeros(25)
    pol = Spread(keep=0.08, pool=1, veto=0.28)
    assert pol.target(25) == 2
    assert pol.select(pts, s, z, z, (64, 64)).tolist() == [0, 17]


def test_spread_select_degenerate_budgets():
    """n ≤ 0 → nothing; n ≥ N → everything, in index order."""
    assert spread_select(PTS, PROB, 0).tolist() == []
    assert spread_select(PTS, PROB, -3).tolist() == []
    assert spread_select(PTS, PROB, 8).tolist() == list(range(8))
    assert spread_select(PTS, PROB, 99).tolist() == list(range(8))
    # budget 1: the global best; budget 2 on cell 64 (one cell): the two best by score
    assert spread_select(PTS, PROB, 1).tolist() == [0]
    assert spread_select(PTS, PROB, 2, cell=64).tolist() == [0, 1]


# --------------------------------------------------------------------------- the controls
RESP = np.array([1.0, 3.0, 3.0, 2.0, 3.0])
PTS5 = np.array([[1, 1], [2, 2], [3, 3], [40, 1], [41, 2]], float)


def test_select_response_ties_go_to_the_earlier_keypoint():
    """Responses 1, 3, 3, 2, 3: top 2 → the first two 3's (1, 2); top 3 → 1, 2, 4; top 4 adds
    the 2 (index 3)."""
    assert select("response", PTS5, RESP, 2).tolist() == [1, 2]
    assert select("response", PTS5, RESP, 3).tolist() == [1, 2, 4]
    assert select("response", PTS5, RESP, 4).tolist() == [1, 2, 3, 4]
    assert select("response", PTS5, RESP, 0).tolist() == [] and select("response", PTS5, RESP, -1).tolist() == []
    assert select("response", PTS5, RESP, 5).tolist() == [0, 1, 2, 3, 4]


def test_select_spread_goes_round_robin_by_response():
    """Cells (32 px): A = {0 (1.0), 1 (3.0), 2 (3.0)}, B = {3 (2.0), 4 (3.0)}.
    n = 2: round 0 → A's best (1; tie with 2 → earlier), B's best (4) → [1, 4].
    n = 3: round 1's best: A's 2 (3.0) before B's 3 (2.0) → [1, 2, 4].
    n = 4: → [1, 2, 3, 4] (the response top-4 too); top-3 by response alone is [1, 2, 4] —
    so n = 2 is where spreading differs from the plain top-n ([1, 2])."""
    assert select("spread", PTS5, RESP, 2).tolist() == [1, 4]
    assert select("spread", PTS5, RESP, 3).tolist() == [1, 2, 4]
    assert select("spread", PTS5, RESP, 4).tolist() == [1, 2, 3, 4]
    # one 64-px cell: the plain top-n again
    assert select("spread", PTS5, RESP, 2, cell=64).tolist() == [1, 2]


def test_select_random_count_and_errors():
    """random: exactly n distinct indices, sorted, reproducible for a seed."""
    a = select("random", PTS5, RESP, 3, np.random.default_rng(7))
    b = select("random", PTS5, RESP, 3, np.random.default_rng(7))
    assert a.dtype == np.int64 and len(a) == 3 and len(set(a.tolist())) == 3
    assert a.tolist() == sorted(a.tolist()) and a.tolist() == b.tolist()
    assert set(a.tolist()) <= set(range(5))
    with pytest.raises(ValueError, match="Generator"):
        select("random", PTS5, RESP, 3)
    with pytest.raises(ValueError, match="unknown selection"):
        select("best", PTS5, RESP, 3)


def _kps(n=10):
    """n keypoints at x = 40·i (each in its own 32-px cell), response i + 1 (strongest last)."""
    return [cv2.KeyPoint(40.0 * i + 1.0, 5.0, 7.0, -1, float(i + 1)) for i in range(n)]


def test_apply_control_counts_of_the_bare_detector():
    """10 candidates. response 0.5 with n_bare = 7 → round(3.5) = 4: the 4 strongest
    (responses 7..10 → indices 6..9); without n_bare, round(0.5·10) = 5 (indices 5..9);
    0.3 of n_bare = 4 → round(1.2) = 1; fraction 1 with n_bare 12 ≥ 10 → all."""
    kps = _kps()
    des = np.arange(10, dtype=np.uint8)[:, None].repeat(4, 1)  # row i = i
    rng = np.random.default_rng(0)
    kept, d = apply_control(kps, des, ("response", 0.5), rng, n_bare=7)
    assert [round(k.response) for k in kept] == [7, 8, 9, 10]
    assert d[:, 0].tolist() == [6, 7, 8, 9]
    kept, d = apply_control(kps, des, ("response", 0.5), rng)
    assert [round(k.response) for k in kept] == [6, 7, 8, 9, 10] and d[:, 0].tolist() == [5, 6, 7, 8, 9]
    kept, _ = apply_control(kps, None, ("response", 0.3), rng, n_bare=4)
    assert [round(k.response) for k in kept] == [10]
    kept, d = apply_control(kps, des, ("spread", 1.0), rng, n_bare=12)
    assert len(kept) == 10 and d is des
    # random: the count, and descriptor rows aligned with the kept keypoints
    kept, d = apply_control(kps, des, ("random", 0.5), rng, n_bare=7)
    assert len(kept) == 4 and [round(k.response) - 1 for k in kept] == d[:, 0].tolist()
    # spread over a grid: every keypoint alone in its cell → the strongest, like response
    kept, _ = apply_control(kps, None, ("spread", 0.5), rng, n_bare=7)
    assert [round(k.response) for k in kept] == [7, 8, 9, 10]
    assert apply_control([], None, ("response", 0.5), rng, n_bare=0) == ([], None)


def test_apply_control_count_equals_the_policy_target():
    """The docstring's promise: a control draws from the same candidates as PIXER and returns
    the same count. keep 0.5 of n_bare = 5 → Spread: 3 (halves up)."""
    kept, _ = apply_control(_kps(), None, ("response", 0.5), np.random.default_rng(0), n_bare=5)
    assert len(kept) == Spread(keep=0.5).target(5) == 3


def _round_robin_reference(points, score, n, cell, tiebreak):
    """spread_select by its definition, in plain Python: order by (score, tiebreak) descending,
    earlier first on ties; a point's round is its rank inside its cell; take by round, then
    by that order."""
    m = len(points)
    tb = [0.0] * m if tiebreak is None else list(tiebreak)
    order = sorted(range(m), key=lambda i: (-score[i], -tb[i], i))
    seen, rounds = {}, {}
    for pos, i in enumerate(order):
        c = (int(points[i][1] // cell), int(points[i][0] // cell))
        rounds[i] = (seen.get(c, 0), pos)
        seen[c] = seen.get(c, 0) + 1
    return sorted(sorted(range(m), key=lambda i: rounds[i])[: max(n, 0)])


def test_spread_select_equals_its_definition_on_random_ties():
    """Cell-border coordinates, tied scores and tied responses, every budget from 0 to m + 1."""
    rng = np.random.default_rng(7)
    for trial in range(300):
        m = int(rng.integers(1, 40))
        pts = np.round(rng.uniform(-40, 120, (m, 2)) / 16) * 16
        score = rng.integers(0, 4, m).astype(float)
        tie = None if trial % 3 == 0 else rng.integers(0, 3, m).astype(float)
        for n in range(m + 2):
            got = spread_select(pts, score, n, 32, tie)
            want = list(range(m)) if n >= m else _round_robin_reference(pts, score, n, 32, tie)
            assert got.tolist() == want, (trial, n)
