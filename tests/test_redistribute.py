"""pixer_cv.spread / spread_indices: exact values by hand, the caller's list, refusals."""
import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.redistribute import spread, spread_indices
from pixer_cv.spreads import quadtree_select, ssc_select


def kps():
    # A, B share the top-left 45-px cell; D is top-right, C bottom-right (64 × 64 image)
    return [cv2.KeyPoint(10, 10, 7, -1, 0.9), cv2.KeyPoint(12, 12, 7, -1, 0.8),
            cv2.KeyPoint(50, 50, 7, -1, 0.1), cv2.KeyPoint(50, 10, 7, -1, 0.5)]


def test_default_grid_by_hand():
    # 32-px cells: A, B in (0, 0), D in (1, 0), C in (1, 1); round 0: A (0.9), D (0.5), C (0.1) → A, D
    assert spread_indices(kps(), 2, (64, 64)).tolist() == [0, 3]
    # the bare top-2 by response would be A, B; one 100-px cell gives exactly that
    assert spread_indices(kps(), 2, (64, 64), cell=100).tolist() == [0, 1]
    # n = 3: round 0 has three cells → A, C, D (input order kept)
    assert spread_indices(kps(), 3, (64, 64, 3)).tolist() == [0, 2, 3]


def test_the_default_cell_is_32_and_auto_adapts():
    # 6 points, n = 5 on 64×64: 32-px cells put all six in cell (0, 0): the top 5 by response.
    # cell="auto" = ⌊√(4096 / 5)⌋ = 28: (30, 1) has a cell of its own and is taken.
    pts = [cv2.KeyPoint(1, 1, 7, -1, 1.0), cv2.KeyPoint(2, 2, 7, -1, 0.9), cv2.KeyPoint(3, 3, 7, -1, 0.8),
           cv2.KeyPoint(30, 1, 7, -1, 0.1), cv2.KeyPoint(5, 5, 7, -1, 0.7), cv2.KeyPoint(6, 6, 7, -1, 0.6)]
    assert spread_indices(pts, 5, (64, 64)).tolist() == [0, 1, 2, 4, 5]
    assert spread_indices(pts, 5, (64, 64), cell=28).tolist() == [0, 1, 2, 3, 4]
    assert spread_indices(pts, 5, (64, 64), cell="auto").tolist() == [0, 1, 2, 3, 4]
    from pixer_cv.redistribute import DEFAULT_CELL
    from pixer_cv.policies import AUTO, parse_policy

    assert DEFAULT_CELL == 32 == parse_policy(AUTO).cell  # wrap()'s default layout


def test_scores_rank_and_ties_go_to_response():
    assert spread_indices(kps(), 2, (64, 64), scores=np.array([0.1, 0.2, 0.9, 0.3])).tolist() == [2, 3]
    # equal scores: the higher response first inside a cell and across cells → A, D
    assert spread_indices(kps(), 2, (64, 64), scores=np.ones(4)).tolist() == [0, 3]


def test_every_layout_takes_the_best_for_one():
    for layout in ("grid", "ssc", "quadtree"):
        assert spread_indices(kps(), 1, (64, 64), layout=layout).tolist() == [0]


def test_ssc_and_quadtree_are_the_spreads_layouts():
    rng = np.random.default_rng(5)
    pts = [cv2.KeyPoint(float(x), float(y), 7, -1, float(r))
           for x, y, r in zip(rng.uniform(0, 300, 200), rng.uniform(0, 200, 200), rng.uniform(0, 1, 200))]
    arr = np.array([kp.pt for kp in pts])
    resp = np.array([kp.response for kp in pts])
    assert np.array_equal(spread_indices(pts, 37, (200, 300), layout="ssc"), ssc_select(arr, resp, 37))
    assert np.array_equal(spread_indices(pts, 37, (200, 300), layout="quadtree"), quadtree_select(arr, resp, 37))


def test_counts_and_returned_objects():
    mine = kps()
    assert spread(mine, 0, (64, 64)) == ()
    out = spread(mine, 10, (64, 64))
    assert isinstance(out, tuple) and len(out) == 4 and all(a is b for a, b in zip(out, mine))
    two = spread(mine, 2, (64, 64))
    assert two[0] is mine[0] and two[1] is mine[3]
    assert spread_indices([], 5, (64, 64)).dtype == np.int64 and len(spread_indices([], 5, (64, 64))) == 0
    assert pixer_cv.spread is spread and pixer_cv.spread_indices is spread_indices


def test_the_callers_list_is_untouched():
    mine = kps()
    before = [(kp.pt, kp.response, kp.size, kp.angle, kp.octave, kp.class_id) for kp in mine]
    ids = [id(kp) for kp in mine]
    spread(mine, 2, (64, 64), scores=np.array([0.1, 0.2, 0.9, 0.3]))
    spread(tuple(mine), 1, (64, 64), layout="ssc")
    assert [id(kp) for kp in mine] == ids and len(mine) == 4
    assert [(kp.pt, kp.response, kp.size, kp.angle, kp.octave, kp.class_id) for kp in mine] == before
    scores = np.array([0.1, 0.2, 0.9, 0.3])
    spread(mine, 2, (64, 64), scores=scores)
    assert scores.tolist() == [0.1, 0.2, 0.9, 0.3]


@pytest.mark.parametrize("args, kwargs, err, msg", [
    ((np.zeros(3), 2, (64, 64)), {}, TypeError, "list or tuple of cv2.KeyPoint, got ndarray"),
    (([cv2.KeyPoint(1, 1, 7), (1, 2)], 1, (64, 64)), {}, TypeError, r"keypoints\[1\] is a tuple"),
    ((None, 1, (64, 64)), {}, TypeError, "got NoneType"),
    ((kps(), -1, (64, 64)), {}, ValueError, "n must be an integer ≥ 0, got -1"),
    ((kps(), 1.5, (64, 64)), {}, ValueError, "got 1.5"),
    ((kps(), True, (64, 64)), {}, ValueError, "got True"),
    ((kps(), 2, (0, 64)), {}, ValueError, "positive integers"),
    ((kps(), 2, (64,)), {}, ValueError, "positive integers"),
    ((kps(), 2, (64.0, 64)), {}, ValueError, "positive integers"),
    ((kps(), 2, (64, 64, 0)), {}, ValueError, r"^image_shape must be \(H, W\) or \(H, W, C\) of positive integers, got \(64, 64, 0\)$"),
    ((kps(), 2, (64, 64)), {"cell": True}, ValueError, "^cell must be a positive integer \\(px\\) or 'auto', got True$"),
    ((kps(), 2, (64, 64)), {"cell": "AUTO"}, ValueError, "or 'auto', got 'AUTO'$"),
    ((kps(), 2, 64), {}, TypeError, "image_shape must be"),
    ((kps(), 2, (64, 64)), {"layout": "GRID"}, ValueError, "^layout must be one of GRID, QUADTREE, SSC, got 'GRID'$"),
    ((kps(), 2, (64, 64)), {"layout": "anms"}, ValueError, "layout must be one of"),
    ((kps(), 2, (64, 64)), {"layout": "ssc", "cell": 32}, ValueError, "cell is the grid's"),
    ((kps(), 2, (64, 64)), {"cell": 0}, ValueError, "cell must be a positive integer"),
    ((kps(), 2, (64, 64)), {"scores": np.ones(3)}, ValueError, r"shape \(4,\)"),
    ((kps(), 2, (64, 64)), {"scores": np.array([1, np.nan, 0, 0])}, ValueError, "^scores must be finite$"),
    (([cv2.KeyPoint(float("nan"), 1, 7)] + kps(), 2, (64, 64)), {}, ValueError, "^keypoint positions must be finite$"),
])
def test_refusals(args, kwargs, err, msg):
    with pytest.raises(err, match=msg):
        spread_indices(*args, **kwargs)


def test_shape_edges_and_what_spread_passes_on():
    # the smallest image and cell are accepted
    assert spread_indices(kps(), 1, (1, 1)).tolist() == [0]
    assert spread_indices(kps(), 2, (64, 64), cell=1).tolist() == [0, 1]  # 1-px cells: every point alone, the top two
    # (H, W) is read in that order: on 64×128 cell="auto" is ⌊√(8192 / 2)⌋ = 64 (on 128×128, 90)
    pts = [cv2.KeyPoint(10, 10, 7, -1, 0.9), cv2.KeyPoint(70, 10, 7, -1, 0.8), cv2.KeyPoint(12, 12, 7, -1, 0.85)]
    assert spread_indices(pts, 2, (64, 128), cell="auto").tolist() == [0, 1]   # 64-px cells: A and B apart
    assert spread_indices(pts, 2, (128, 128), cell="auto").tolist() == [0, 2]  # 90-px cells: one cell, the top two
    # nothing to choose: every keypoint, without reading positions
    bad = [cv2.KeyPoint(float("nan"), 1, 7)] + kps()
    assert spread_indices(bad, 5, (64, 64)).tolist() == [0, 1, 2, 3, 4]
    for n in (0, 2):
        assert spread_indices(kps(), n, (64, 64)).dtype == np.int64
    # spread() passes every argument on
    scores = np.array([0.1, 0.2, 0.9, 0.3])
    mine = kps()
    assert spread(mine, 2, (64, 64), scores=scores) == (mine[2], mine[3])
    assert spread(mine, 2, (64, 64), cell=100) == (mine[0], mine[1])
    assert spread(mine, 1, (64, 64), layout="quadtree") == (mine[0],)
    pts2 = [cv2.KeyPoint(float(x), float(y), 7, -1, float(r)) for x, y, r in
            zip(np.linspace(0, 60, 12), np.linspace(0, 60, 12) % 17, np.linspace(1, 0.1, 12))]
    for layout in ("ssc", "quadtree"):
        assert [pts2.index(k) for k in spread(pts2, 5, (64, 64), layout=layout)] == \
            spread_indices(pts2, 5, (64, 64), layout=layout).tolist()
