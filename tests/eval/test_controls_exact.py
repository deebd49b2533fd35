"""controls by hand where mutmut found the suite silent (issue #41 item 5): messages, tie
orders, the prior's veto count, the parser's edges and the count boundaries."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.eval.controls import CONTROLS, apply_control, check_control, parse_control, select
from pixer_cv.eval.position_prior import PositionPrior


def test_selector_messages_name_what_is_missing():
    pts, resp = np.zeros((3, 2)), np.arange(3.0)
    with pytest.raises(ValueError, match="^the random selection needs a numpy Generator$"):
        select("random", pts, resp, 1)
    with pytest.raises(ValueError, match="^the score-top selection needs S at the keypoints$"):
        select("score-top", pts, resp, 1)
    prior = PositionPrior(np.ones((2, 2)))
    for kw in ({}, {"prior": prior}, {"shape": (10, 10)}):
        with pytest.raises(ValueError, match="^the position-prior selection needs a PositionPrior and the image shape$"):
            select("position-prior", pts, resp, 1, **kw)
    with pytest.raises(ValueError, match=r"^unknown selection 'octree'; choose from"):
        select("octree", pts, resp, 1)
    assert select("RESPONSE", pts, resp, 1).tolist() == [2]  # names are case-free


def test_response_ties_keep_the_detector_order():
    """300 responses in three values: the top 50 are the first 50 of the best value, in index
    order (a stable sort; an unstable one picks other tied keypoints)."""
    r = np.random.default_rng(0).integers(0, 3, 300).astype(float)
    best = np.flatnonzero(r == r.max())
    assert select("response", np.zeros((300, 2)), r, 50).tolist() == best[:50].tolist()


def test_score_top_breaks_score_ties_by_the_higher_response():
    pts = np.zeros((3, 2))
    assert select("score-top", pts, np.array([1.0, 2.0, 3.0]), 1, score=np.array([1.0, 1.0, 0.5])).tolist() == [1]
    assert select("score-top", pts, np.array([1.0, 2.0, 3.0]), 2, score=np.array([0.2, 0.9, 0.5])).tolist() == [1, 2]


def test_position_prior_vetoes_ceil_a_fifth_then_spreads_over_its_cell():
    """10 points, the prior rising left to right: ⌈0.2 · 10⌉ = 2 vetoed (the two left-most),
    the rest spread over the grid by response; cell 8 vs the default 32 matters."""
    prior = PositionPrior(np.array([[0.0, 0.25, 0.5, 0.75, 1.0]]))  # one row, 5 columns
    xs = np.array([1.0, 3.0, 21.0, 23.0, 41.0, 43.0, 61.0, 63.0, 81.0, 83.0])
    pts = np.c_[xs, np.full(10, 5.0)]
    resp = np.array([9.0, 8, 7, 6, 5, 4, 3, 2, 1, 0.5])
    got = select("position-prior", pts, resp, 4, prior=prior, shape=(10, 100))
    # 32-px cells: {2, 3} (x 21, 23), {4, 5, 6, 7} (x 41–63), {8, 9}: round 0 takes 2, 4, 8, round 1
    # the best second: 3 (response 6)
    assert got.tolist() == [2, 3, 4, 8]
    fine = select("position-prior", pts, resp, 4, cell=8, prior=prior, shape=(10, 100))
    assert fine.tolist() == [2, 4, 6, 8]  # 8-px cells: one point per cell, best first
    # the veto never leaves fewer than n: with n = 9 only 10 − 9 = 1 is vetoed — of the two at
    # prior 0, the weaker response (index 1)
    assert select("position-prior", pts, resp, 9, prior=prior, shape=(10, 100)).tolist() == [0] + list(range(2, 10))


def test_select_all_when_n_reaches_the_count_and_the_default_cell():
    pts, resp = np.zeros((3, 2)), np.arange(3.0)
    assert select("random", pts, resp, 3).tolist() == [0, 1, 2]  # n = N: nothing drawn, no rng needed
    near = np.array([[1.0, 1.0], [32.5, 1.0], [2.0, 1.0]])  # x = 32.5: the second 32-px cell
    assert select("spread", near, np.array([3.0, 1.0, 2.0]), 2).tolist() == [0, 1]
    assert select("spread", near, np.array([3.0, 1.0, 2.0]), 2, cell=33).tolist() == [0, 2]
    for n in (3, 4):
        out = select("spread", pts, resp, n)
        assert out.tolist() == [0, 1, 2] and out.dtype == np.int64
    assert select("spread", pts.reshape(3, 1, 2), resp.reshape(3, 1), 2).tolist() == [1, 2]  # (N, 1, 2) points


def test_parse_and_check_control_edges():
    assert parse_control("spread:1") == ("spread", 1.0) and parse_control(" SSC :0.5") == ("ssc", 0.5)
    assert parse_control("") is None and parse_control(None) is None
    for bad in ("spread", "spread:x", "spread:nan", "spread:inf", "a:b:1"):
        with pytest.raises(ValueError, match=r"^control must look like KIND:FRACTION with KIND in .*got "
                                             + repr(bad).replace("(", r"\(") + "$"):
            parse_control(bad)
    for frac in (0.0, -0.5, 1.0000001, 2.0):
        with pytest.raises(ValueError, match=rf"^control fraction must be in \(0, 1\], got {frac}$"):
            check_control(("spread", frac))
    assert check_control(("Spread", 1)) == ("spread", 1.0)
    assert CONTROLS[:3] == ("random", "response", "spread")


def test_apply_control_count_boundaries():
    kps = [cv2.KeyPoint(float(x), 5.0, 7, -1, float(r)) for x, r in ((1, 3.0), (40, 2.0), (80, 1.0))]
    des = np.arange(3, dtype=np.uint8).reshape(3, 1)
    kept, d = apply_control(kps, des, ("response", 1.0), np.random.default_rng(0))
    assert kept == kps and d is des  # nothing to choose: the input as it is
    kept, d = apply_control(kps[:1], des[:1], ("response", 0.5), np.random.default_rng(0))
    assert len(kept) == 1 and d.tolist() == [[0]]  # ⌊0.5·1 + ½⌋ = 1 of 1: kept
    kept, d = apply_control(kps, des, ("response", 1.0), np.random.default_rng(0), n_bare=2)
    assert [k.response for k in kept] == [3.0, 2.0] and d.tolist() == [[0], [1]]
    assert apply_control([], None, ("spread", 1.0), np.random.default_rng(0)) == ([], None)
