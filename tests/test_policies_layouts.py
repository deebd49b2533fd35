"""Spread's layouts and the count-adaptive cell (issue #40 item 4): S ranks inside SSC and the
quadtree as it does inside the grid; ``cell=auto`` adapts the grid to the count. Values by hand."""
from __future__ import annotations

import numpy as np
import pytest

from pixer_cv.eval.controls import select
from pixer_cv.policies import AUTO, Spread, parse_policy
from pixer_cv.spreads import LAYOUTS, auto_cell

# A(0,0) B(1,0) C(0,1) clumped, D(100,0) E(0,100) F(100,100) alone (tests/eval/test_controls_spreads.py)
CORNER = np.array([[0, 0], [1, 0], [0, 1], [100, 0], [0, 100], [100, 100.0]])
CORNER_RESP = np.array([10, 9, 8, 3, 2, 1.0])


def test_text_forms_and_refusals():
    assert parse_policy("spread:keep=1,pool=1.5,layout=ssc") == Spread(keep=1.0, pool=1.5, layout="ssc")
    assert parse_policy("spread:keep=1,pool=1.5,cell=auto").cell == 0
    assert parse_policy("spread:1,1.5,score,0,auto").cell == 0  # positional cell
    assert parse_policy("spread:0.5,layout=quadtree,cell=AUTO") == Spread(keep=0.5, layout="quadtree", cell=0)
    assert sorted(LAYOUTS.names()) == ["GRID", "QUADTREE", "SSC"]
    for bad in ("spread:layout=octree", "spread:cell=-1", "spread:cell=big", "spread:layout=SSC"):
        with pytest.raises(ValueError):
            parse_policy(bad)
    auto = parse_policy(AUTO)  # the default (issue #46): the response over 32-px cells
    assert (auto.layout, auto.cell, auto.min_cell, auto.rank, auto.pool) == ("grid", 32, 0, "response", 1.5)
    learned = parse_policy("pixer")  # PIXER's learned choice: S over the 32-px grid
    assert (learned.layout, learned.cell, learned.min_cell, learned.rank, learned.pool) == ("grid", 32, 0, "score", 1.5)


@pytest.mark.parametrize("layout", ["ssc", "quadtree", "grid"])
def test_response_ranked_layouts_are_the_controls(layout):
    """rank=response, no veto: the policy's choice is the control of that name (same candidates,
    the bare count 4 of 6)."""
    pol = Spread(keep=1.0, pool=1.5, rank="response", layout=layout)
    ones = np.ones(6, np.float32)
    got = pol.select(CORNER, ones, ones * 0, CORNER_RESP, (101, 101), n_bare=4)
    assert got.tolist() == select({"grid": "spread"}.get(layout, layout), CORNER, CORNER_RESP, 4).tolist()


@pytest.mark.parametrize("layout", ["ssc", "quadtree"])
def test_score_ranks_inside_ssc_and_the_quadtree(layout):
    """S = P (U = 0): A .1, B .9, C .2, D .3, E .4, F .5. SSC at n = 4: sides up to 198 keep
    B (which covers A and C), F, E, D; at 199 D (100, 0), 99 px from B (1, 0), is covered (3
    left): the search ends at side 198 and keeps its 4. The quadtree: the root's four
    children, the clump's best by S is B. By response both keep A instead of B (SSC: side
    200, D 100 px from A)."""
    s = np.array([0.1, 0.9, 0.2, 0.3, 0.4, 0.5], np.float32)
    pol = Spread(keep=1.0, pool=1.5, rank="score", layout=layout)
    got = pol.select(CORNER, s, np.zeros(6, np.float32), CORNER_RESP, (101, 101), n_bare=4)
    assert got.tolist() == [1, 3, 4, 5]
    by_resp = Spread(keep=1.0, pool=1.5, rank="response", layout=layout)
    assert by_resp.select(CORNER, s, np.zeros(6, np.float32), CORNER_RESP, (101, 101), n_bare=4).tolist() == [0, 3, 4, 5]


def test_auto_cell_by_hand():
    """⌊√(H·W / n)⌋: KITTI's 376 × 1241 at 150 → √3110.8 = 55.8 → 55; at 2000 → √233.3 → 15;
    an image smaller than the count → 1 px."""
    assert auto_cell((376, 1241), 150) == 55
    assert auto_cell((376, 1241), 2000) == 15
    assert auto_cell((100, 100), 4) == 50 and auto_cell((10, 10), 1) == 10
    assert auto_cell((2, 2), 10) == 1
    for bad in (((0, 10), 1), ((10, 10), 0)):
        with pytest.raises(ValueError):
            auto_cell(*bad)


def test_the_adaptive_grid_spreads_a_low_budget():
    """100 × 100 px, 4 of 6: 32-px cells put the four strongest (10, 9, 8, 7, one quadrant)
    in four cells, round 0 takes them all; the auto cell ⌊√(10⁴/4)⌋ = 50 puts them in one cell,
    so round 0 takes 10, 1 (90,90), 0.5 (60,10), round 1 adds 9."""
    pts = np.array([[10, 10], [40, 10], [10, 40], [40, 40], [90, 90], [60, 10.0]])
    resp = np.array([10, 9, 8, 7, 1, 0.5])
    ones = np.ones(6, np.float32)
    fixed = Spread(n=4, pool=1.0, rank="response")
    adaptive = Spread(n=4, pool=1.0, rank="response", cell=0)
    assert fixed.select(pts, ones, ones * 0, resp, (100, 100)).tolist() == [0, 1, 2, 3]
    assert adaptive.select(pts, ones, ones * 0, resp, (100, 100)).tolist() == [0, 1, 4, 5]
    # the cell veto reads the same adaptive cell: vetoing half of each 50-px cell's candidates
    # (by S, ties by the lower response) leaves 10, 9 of the quadrant's four and 1, 0.5
    s = np.array([0.9, 0.8, 0.1, 0.2, 0.5, 0.5], np.float32)
    veto = Spread(n=4, pool=1.0, rank="response", cell=0, veto=0.5, veto_in="cell")
    assert veto.select(pts, s, ones * 0, resp, (100, 100)).tolist() == [0, 1, 4, 5]


@pytest.mark.parametrize("text", ["spread:keep=1,pool=1.5,layout=ssc",
                                  "spread:keep=1,pool=1.5,layout=quadtree,rank=response",
                                  "spread:keep=1,pool=1.5,cell=auto"])
def test_wrapped_layouts_keep_the_configured_count(text):
    """The count contract holds for every layout (the wrapper is the policy's one caller)."""
    import cv2

    import pixer_cv
    from pixer_cv.data.sequences import load_sequence

    image = load_sequence("sample", max_frames=1).image(0)
    bare = cv2.ORB_create(500).detect(image, None)
    kps = pixer_cv.wrap(cv2.ORB_create(500), policy=text).detect(image, None)
    assert len(kps) == len(bare) == 500


def test_min_cell_bounds_the_adaptive_cell_by_hand():
    p = parse_policy("spread:keep=1,pool=1.5,rank=response,cell=auto,min_cell=32")
    assert (p.cell, p.min_cell) == (0, 32)
    kitti = (376, 1241)  # H·W = 466616
    assert p.cell_for(kitti, 2000) == 32  # ⌊√233.3⌋ = 15 → 32
    assert p.cell_for(kitti, 455) == 32   # ⌊√1025.5⌋ = 32
    assert p.cell_for(kitti, 456) == 32   # ⌊√1023.3⌋ = 31 → 32
    assert p.cell_for(kitti, 454) == 32   # ⌊√1027.8⌋ = 32
    assert p.cell_for(kitti, 300) == 39   # ⌊√1555.4⌋ = 39
    assert p.cell_for(kitti, 150) == 55   # ⌊√3110.8⌋ = 55
    assert p.cell_for((480, 640), 300) == 32 and p.cell_for((480, 640), 150) == 45
    assert p.cell_for(kitti, 0) == 683    # a zero target reads as one: ⌊√466616⌋
    assert Spread(cell=0).cell_for(kitti, 2000) == 15   # no bound
    assert Spread(cell=24).cell_for(kitti, 150) == 24   # a fixed cell ignores the count


def test_min_cell_refusals():
    with pytest.raises(ValueError, match="min_cell bounds cell=auto from below"):
        Spread(cell=32, min_cell=32)
    with pytest.raises(ValueError, match="got min_cell=-1, cell=0"):
        Spread(cell=0, min_cell=-1)
    with pytest.raises(TypeError, match="min_cell must be an integer"):
        Spread(cell=0, min_cell=32.5)
    assert Spread(cell=32, min_cell=0).cell_for((10, 10), 1) == 32


def test_min_cell_equals_the_grid_above_and_autogrid_below():
    rng = np.random.default_rng(3)
    shape = (376, 1241)
    pts = np.c_[rng.uniform(0, 1241, 1500), rng.uniform(0, 376, 1500)]
    resp = rng.uniform(0, 1, 1500)
    bounded = Spread(rank="response", cell=0, min_cell=32)
    for n_bare, same_as in ((1000, Spread(rank="response", cell=32)), (600, Spread(rank="response", cell=32)),
                            (300, Spread(rank="response", cell=0)), (100, Spread(rank="response", cell=0))):
        got = bounded.select(pts, None, None, resp, shape, n_bare=n_bare)
        assert np.array_equal(got, same_as.select(pts, None, None, resp, shape, n_bare=n_bare))
        assert len(got) == n_bare
