"""Spread inside the grid (issue #34 item 3): the per-cell veto and the utility ranking, by hand."""
from __future__ import annotations

import numpy as np
import pytest

from pixer_cv.policies import Spread, cell_veto, parse_policy


def test_cell_veto_by_hand():
    """cell 10 px: A = four points of utility .1 .4 .3 .2, B = one of utility 0. Half of A is
    vetoed (⌈2⌉: .1 and .2), B keeps its only one; with k = 4 the best vetoed (.2) comes back."""
    pts = np.array([[1, 1], [2, 2], [3, 3], [4, 4], [15, 1]], float)
    bad = np.array([0.1, 0.4, 0.3, 0.2, 0.0])
    resp = np.ones(5)
    assert cell_veto(pts, bad, resp, 0.5, 10, 0).tolist() == [1, 2, 4]
    assert cell_veto(pts, bad, resp, 0.5, 10, 4).tolist() == [1, 2, 3, 4]
    assert cell_veto(pts, bad, resp, 0.5, 10, 5).tolist() == [0, 1, 2, 3, 4]
    assert cell_veto(pts, bad, resp, 0.0, 10, 0).tolist() == [0, 1, 2, 3, 4]


def test_cell_veto_ties_go_by_response_and_a_cell_is_never_emptied():
    pts = np.array([[1, 1], [2, 2]], float)
    assert cell_veto(pts, np.array([0.5, 0.5]), np.array([2.0, 1.0]), 0.5, 32, 0).tolist() == [0]
    assert cell_veto(pts, np.array([0.5, 0.5]), np.array([1.0, 2.0]), 0.99, 32, 0).tolist() == [1]


def test_spread_ranked_by_utility_inside_the_grid():
    """Two cells of two: rank by utility takes each cell's higher-utility point first."""
    pts = np.array([[1, 1], [2, 2], [40, 1], [41, 2]], float)
    util = np.array([0.9, 0.1, 0.2, 0.8])
    resp = np.array([1.0, 5.0, 5.0, 1.0])  # response would pick the others
    pol = parse_policy("spread:n=2,pool=1,rank=utility")
    assert pol.needs_utility() and pol.needs_maps() and not pol.widens()
    chosen = pol.select(pts, np.full(4, 0.5), np.zeros(4), resp, (64, 64), utility_at=util)
    assert chosen.tolist() == [0, 3]
    assert parse_policy("spread:n=2,pool=1,rank=response").select(
        pts, np.full(4, 0.5), np.zeros(4), resp, (64, 64)).tolist() == [1, 2]
    with pytest.raises(ValueError, match="utility map"):
        pol.select(pts, np.full(4, 0.5), np.zeros(4), resp, (64, 64))


def test_spread_cell_veto_then_response():
    """veto_in=cell, veto .5 by utility: each cell loses its low-utility point, response ranks
    what is left (the high-response low-utility points are gone)."""
    pts = np.array([[1, 1], [2, 2], [40, 1], [41, 2]], float)
    util = np.array([0.9, 0.1, 0.2, 0.8])
    resp = np.array([1.0, 5.0, 5.0, 1.0])
    pol = Spread(n=2, pool=1.0, rank="response", veto=0.5, veto_by="utility", veto_in="cell")
    assert not pol.widens()  # only the image-wide utility veto widens
    assert Spread(veto=0.2, veto_by="utility").widens()
    assert pol.select(pts, np.full(4, 0.5), np.zeros(4), resp, (64, 64), utility_at=util).tolist() == [0, 3]
    with pytest.raises(ValueError, match="veto_in"):
        Spread(veto_in="row")


def test_cells_are_two_dimensional_in_the_veto():
    """cell 10: P0 (1, 1) .9 and P1 (2, 2) .1 share cell (0, 0); P2 (3, 15) .05 is alone in
    (0, 1), P3 (15, 3) .5 alone in (1, 0). Half of (0, 0) goes (P1); the lone ones stay.
    A cell from x alone would pool P0-P2 (veto P2, P1); from y alone P0, P1, P3 (veto P1, P3)."""
    pts = np.array([[1, 1], [2, 2], [3, 15], [15, 3]], float)
    bad = np.array([0.9, 0.1, 0.05, 0.5])
    assert cell_veto(pts, bad, np.ones(4), 0.5, 10, 0).tolist() == [0, 2, 3]


def test_cells_are_two_dimensional_in_the_round_robin():
    """cell 10, n = 4: A (1, 1) 9 and D (3, 3) 6 share (0, 0); B (2, 15) 5 is in (0, 1), C (15, 2) 7
    in (1, 0), E (25, 4) 4 in (2, 0). Round 0 takes the best of each of the four cells:
    A, C, B, E. Cells from x alone would take D before B ... (A, C, E, D); from y alone A, B, C, D."""
    from pixer_cv.policies import spread_select

    pts = np.array([[1, 1], [2, 15], [15, 2], [3, 3], [25, 4]], float)  # A B C D E
    score = np.array([9.0, 5.0, 7.0, 6.0, 4.0])
    assert spread_select(pts, score, 4, 10).tolist() == [0, 1, 2, 4]
    assert spread_select(pts, score, 3, 10).tolist() == [0, 1, 2]  # round 0, best cells first
