"""The spread controls (issue #40): ``ssc`` and ``quadtree`` on hand-built point sets with
answers worked out by hand, the property every selector of SELECTORS keeps (exactly n distinct
indices of its input, invariant to input order when responses are distinct), and each
instrument accepting both names."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pixer_cv.eval.controls import CONTROLS, SELECTORS, parse_control, select
from pixer_cv.eval.position_prior import PositionPrior
from pixer_cv.spreads import quadtree_select, ssc_select

LINE = np.c_[np.arange(10.0), np.zeros(10)]  # x = 0 … 9 on one row
LINE_RESP = -np.arange(10.0)                  # the leftmost strongest

# a clustered corner: A(0,0) 10, B(1,0) 9, C(0,1) 8 — and three lone corners D 3, E 2, F 1
CORNER = np.array([[0, 0], [1, 0], [0, 1], [100, 0], [0, 100], [100, 100.0]])
CORNER_RESP = np.array([10, 9, 8, 3, 2, 1.0])


@pytest.mark.parametrize("n, expect", [(1, [0]), (3, [0, 4, 8]), (4, [0, 3, 6, 9]), (5, [0, 2, 4, 6, 8]),
                                       (9, [0, 1, 2, 3, 4, 5, 6, 7, 8])])
def test_ssc_on_a_line(n, expect):
    """Side s keeps every g-th point, g = max(1, ⌈s/2⌉); the search keeps survivors(lo) ≥ n >
    survivors(hi) and takes the n best of side lo's survivors (issue #47: one covering).
    n = 5: 0|19 → 9 (2 kept) → 4 (5) → 6 (4) → 5 (4): side 4 keeps 0, 2, 4, 6, 8. n = 3:
    9 (2) → 4 (5) → 6 (4) → 7 (3) → 8 (3): side 8, g = 4: 0, 4, 8. n = 4: 9 → 4 → 6 (4) →
    7 (3): side 6, g = 3: 0, 3, 6, 9. n = 1: side 19 keeps the strongest alone. n = 9: 9 → 4
    (5) → 2 (10) → 3 (5): side 2 keeps all 10, its 9 best 0 … 8. (The results equal the old
    top-up's on this line; the corner below is where they part.)"""
    assert ssc_select(LINE, LINE_RESP, n).tolist() == expect
    mirrored = ssc_select(LINE, -LINE_RESP, n)  # the rightmost strongest: the mirror image
    assert sorted((9 - mirrored).tolist()) == expect


@pytest.mark.parametrize("n, expect", [(1, [0]), (3, [0, 3, 6]), (4, [0, 3, 5, 7]), (5, [0, 2, 4, 6, 8]),
                                       (9, [0, 1, 2, 3, 4, 5, 6, 7, 8])])
def test_quadtree_on_a_line(n, expect):
    """A flat box (H = 0 → 1 px) gives min(n, 9) strips of width 9 / n_init, each keeping its
    strongest (leftmost): n = 4, width 2.25: strips {0,1,2} {3,4} {5,6} {7,8,9} → 0, 3, 5, 7;
    n = 9: 9 strips (x = 9 joins the last) → 9 winners, the top 9."""
    assert quadtree_select(LINE, LINE_RESP, n).tolist() == expect


@pytest.mark.parametrize("n, ssc, quad", [(2, [0, 3], [0, 3]), (4, [0, 3, 4, 5], [0, 3, 4, 5]),
                                          (5, [0, 1, 2, 3, 4], [0, 1, 2, 3, 4])])
def test_a_clustered_corner(n, ssc, quad):
    """Response top-4 is A, B, C, D (the clump). n = 4: both keep A and the three lone corners
    (SSC: sides 3 … 200 keep A, D, E, F — B and C lie within A's square —, side 201 only A:
    the search ends at side 200; the quadtree's first split gives four one-winner nodes).
    n = 2: SSC at side 200 again (4 ≥ 2 survivors, side 201 one): its 2 best, A and D; the
    quadtree splits the root (4 nodes > 2) and keeps the 2 best winners A, D.
    n = 5: SSC's sides 3 … 200 keep 4 < 5; side 2 (squares of half side 1: A, B, C are 1 px
    apart, not < 1) keeps all 6: its 5 best, A, B, C, D, E. (Issue #47: the old top-up took
    side 3's A, D, E, F and added side 2's B — 0, 1, 3, 4, 5 — points from two coverings.)
    The quadtree splits the clump's node until A, B, C part (6 nodes) and keeps the 5 best."""
    assert select("response", CORNER, CORNER_RESP, 4).tolist() == [0, 1, 2, 3]
    assert ssc_select(CORNER, CORNER_RESP, n).tolist() == ssc
    assert quadtree_select(CORNER, CORNER_RESP, n).tolist() == quad
    assert select("ssc", CORNER, CORNER_RESP, n).tolist() == ssc
    assert select("quadtree", CORNER, CORNER_RESP, n).tolist() == quad


def test_quadtree_strips_by_aspect_and_the_boundary_rule():
    """A 300 × 100 box → 3 strips of 100 px; (100, 0) sits on the first boundary and goes right,
    where its 4.5 beats (150, 50)'s 4: winners (0,0), (100,0), (300,100) — the right edge stays
    in the last strip."""
    pts = np.array([[0, 0], [10, 10], [150, 50], [160, 60], [300, 100], [290, 90], [100, 0.0]])
    resp = np.array([6, 5, 4, 1, 3, 2, 4.5])
    assert quadtree_select(pts, resp, 3).tolist() == [0, 4, 6]
    assert select("response", pts, resp, 3).tolist() == [0, 1, 6]


def test_quadtree_splits_the_fullest_node_first_near_n():
    """After the root's split, nodes TL (3 points), TR (2), BL, BR: 4 + 3·2 > 5, so one at a
    time, most points first: TL parts into 3 → 6 nodes ≥ 5; TR stays whole (its best, 10,
    wins it). The 5 best winners: 10, 3, 2, 1, 0.5. (TR first would give 3, 10, 9, 0.5, 0.4.)"""
    pts = np.array([[0, 0], [40, 0], [0, 40], [60, 0], [90, 0], [0, 100], [100, 100.0]])
    resp = np.array([1, 2, 3, 10, 9, 0.5, 0.4])
    assert quadtree_select(pts, resp, 5).tolist() == [0, 1, 2, 3, 5]


def test_ties_degenerate_positions_and_edge_counts():
    """Equal responses rank by the tiebreak, then by input order; points all at one position:
    SSC's and the quadtree's single survivor/node, filled by response (5 then 4 of 1, 5, 2, 4, 3)."""
    pts = np.array([[0, 0], [10, 0], [20, 0.0]])
    ones = np.ones(3)
    for fn in (ssc_select, quadtree_select):
        assert fn(pts, ones, 1).tolist() == [0]
        assert fn(pts, ones, 1, tiebreak=np.array([0, 0, 1.0])).tolist() == [2]
        same = np.full((5, 2), 3.0)
        assert fn(same, np.array([1, 5, 2, 4, 3.0]), 2).tolist() == [1, 3]
        assert fn(pts, ones, 0).tolist() == [] and fn(pts, ones, 3).tolist() == [0, 1, 2]
        assert fn(pts, ones, 7).tolist() == [0, 1, 2]
        assert fn(pts, ones, 2).dtype == np.int64


PRIOR = PositionPrior(np.arange(8.0).reshape(2, 4) / 8.0)


@st.composite
def _point_sets(draw):
    m = draw(st.integers(2, 40))
    xy = draw(st.lists(st.tuples(st.integers(0, 60), st.integers(0, 40)), min_size=m, max_size=m))
    resp = np.asarray(draw(st.permutations(range(m))), np.float64) + 0.5  # distinct responses
    n = draw(st.integers(1, m - 1))
    perm = np.asarray(draw(st.permutations(range(m))))
    return np.asarray(xy, np.float64) + 0.25, resp, n, perm


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_point_sets())
def test_every_selector_returns_exactly_n_of_its_input_in_any_order(case):
    """Every selector in SELECTORS: exactly n distinct sorted indices of its input; with
    distinct responses (and S), the same points whatever the input order (random: same count)."""
    pts, resp, n, perm = case
    score = resp[::-1].copy()  # distinct, and another order than the responses
    for name in SELECTORS:
        kw = dict(rng=np.random.default_rng(0), score=score, prior=PRIOR, shape=(41, 61))
        idx = select(name, pts, resp, n, **kw)
        assert len(idx) == n and len(set(idx.tolist())) == n and idx.dtype == np.int64, name
        assert np.all(np.diff(idx) > 0) and idx.min() >= 0 and idx.max() < len(pts), name
        if name.lower() == "random":
            continue
        kw["score"] = score[perm]
        again = select(name, pts[perm], resp[perm], n, **kw)
        assert sorted(perm[again].tolist()) == idx.tolist(), name


def test_every_vo_control_parses_and_table_runs_them():
    """`vo --control ssc:1` / `quadtree:0.5` parse; `table` accepts both as variants."""
    from pixer_cv.eval.table import VARIANTS, _check_variants

    assert {"ssc", "quadtree"} <= set(CONTROLS) <= set(VARIANTS)
    assert parse_control("ssc:1") == ("ssc", 1.0) and parse_control("QUADTREE:0.5") == ("quadtree", 0.5)
    _check_variants(("baseline", "pixer", "ssc", "quadtree"), 1)
    with pytest.raises(ValueError, match="baseline and a wrapped variant, default or pixer"):
        _check_variants(("baseline", "ssc"), 1)
    with pytest.raises(ValueError, match="unknown control"):
        parse_control("octree:1")


def test_apply_control_keeps_the_count_with_ssc_and_quadtree():
    """The VO front-ends' entry: the bare count n_bare = 4 of 6 over-detected candidates."""
    import cv2

    from pixer_cv.eval.controls import apply_control

    kps = [cv2.KeyPoint(float(x), float(y), 7, -1, float(r)) for (x, y), r in zip(CORNER, CORNER_RESP)]
    des = np.arange(6, dtype=np.uint8).reshape(6, 1)
    for kind in ("ssc", "quadtree"):
        kept, d = apply_control(kps, des, (kind, 1.0), np.random.default_rng(0), n_bare=4)
        assert [(k.pt, k.response) for k in kept] == [(tuple(CORNER[i]), CORNER_RESP[i]) for i in (0, 3, 4, 5)]
        assert d.ravel().tolist() == [0, 3, 4, 5]


def test_cli_vo_and_table_accept_ssc_and_quadtree(tmp_path):
    """The CLI parses `vo --control ssc:1` and `table --variants …,ssc,quadtree` (parse level)."""
    import argparse

    from pixer_cv.cli import vo as cli_vo

    parser = argparse.ArgumentParser()
    cli_vo.register(parser.add_subparsers())
    args = parser.parse_args(["vo", "sample", "--control", "ssc:1"])
    assert parse_control(args.control) == ("ssc", 1.0)
    args = parser.parse_args(["table", "sample", "--out", str(tmp_path), "--variants",
                              "baseline,pixer,ssc,quadtree"])
    assert args.variants.split(",")[2:] == ["ssc", "quadtree"]


def test_match_quality_measures_ssc_and_quadtree():
    from pixer_cv.eval.match_quality import SELECTIONS

    assert SELECTIONS[-2:] == ("ssc", "quadtree")
