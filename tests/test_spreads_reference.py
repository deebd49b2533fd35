"""The spreads against plain reference implementations written from their docstrings (issue #41
item 5: mutmut found the hand-built cases too few). The references are the slow, obvious form —
all-pairs distances, explicit per-cell counters, a node list rebuilt each round — and must
agree index for index on random point sets with duplicates, ties and flat boxes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv import spreads


def ref_order(key, tiebreak=None):
    m = len(key)
    tb = np.zeros(m) if tiebreak is None else np.asarray(tiebreak, float)
    return sorted(range(m), key=lambda i: (-float(key[i]), -float(tb[i]), i))


def ref_grid(points, key, n, cell, tiebreak=None):
    m = len(points)
    if n >= m:
        return list(range(m))
    if n <= 0:
        return []
    seen, rounds = {}, []
    for pos, i in enumerate(ref_order(key, tiebreak)):
        c = (math.floor(points[i][0] / cell), math.floor(points[i][1] / cell))
        rounds.append((seen.get(c, 0), pos, i))
        seen[c] = seen.get(c, 0) + 1
    return sorted(i for _, _, i in sorted(rounds)[:n])


def ref_survivors(ranked_pts, half, limit):
    if half <= 0:
        return list(range(min(len(ranked_pts), limit + 1)))
    out = []
    for k, (x, y) in enumerate(ranked_pts):
        if all(max(abs(x - ranked_pts[s][0]), abs(y - ranked_pts[s][1])) >= half for s in out):
            out.append(k)
            if len(out) > limit:
                break
    return out


def ref_finish(first, order, n):
    chosen = list(first[:n])
    for i in order:
        if len(chosen) >= n:
            break
        if i not in chosen:
            chosen.append(i)
    return sorted(chosen)


def ref_ssc_side(points, key, n, tiebreak=None):
    """The side lo where SSC's search ends: survivors(lo) ≥ n > survivors(lo + 1) on its path
    (the top side, one survivor, when n = 1)."""
    ranked = [tuple(points[i]) for i in ref_order(key, tiebreak)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    extent = max(max(xs) - min(xs), max(ys) - min(ys))
    lo, hi = 0, math.floor(2 * extent) + 1
    if len(ref_survivors(ranked, hi / 2, n)) >= n:
        return hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if len(ref_survivors(ranked, mid / 2, n)) >= n:
            lo = mid
        else:
            hi = mid
    return lo


def ref_ssc(points, key, n, tiebreak=None):
    """The n best survivors (rank order) of the one covering at the side the search ends at."""
    m = len(points)
    if n >= m:
        return list(range(m))
    if n <= 0:
        return []
    order = ref_order(key, tiebreak)
    ranked = [tuple(points[i]) for i in order]
    kept = ref_survivors(ranked, ref_ssc_side(points, key, n, tiebreak) / 2, n)
    return sorted(order[k] for k in kept[:n])


def ref_quadtree(points, key, n, tiebreak=None):
    m = len(points)
    if n >= m:
        return list(range(m))
    if n <= 0:
        return []
    order = ref_order(key, tiebreak)
    rank = {i: r for r, i in enumerate(order)}
    xs, ys = [float(p[0]) for p in points], [float(p[1]) for p in points]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    k0 = max(1, min(n, math.floor((x1 - x0) / max(y1 - y0, 1.0) + 0.5)))
    w = (x1 - x0) / k0
    nodes = []
    for k in range(k0):
        if k0 == 1:
            mem = list(range(m))
        else:
            mem = [i for i in range(m) if min(int((xs[i] - x0) // w), k0 - 1) == k]
        if mem:
            nodes.append([x0 + k * w, x1 if k == k0 - 1 else x0 + (k + 1) * w, y0, y1, mem])

    def splittable(nd):
        mem = nd[4]
        return len(mem) > 1 and len({(xs[i], ys[i]) for i in mem}) > 1

    def kids(nd):
        xl, xh, yl, yh, mem = nd
        mx, my = (xl + xh) / 2, (yl + yh) / 2
        out = []
        for r, d, box in ((0, 0, (xl, mx, yl, my)), (1, 0, (mx, xh, yl, my)),
                          (0, 1, (xl, mx, my, yh)), (1, 1, (mx, xh, my, yh))):
            part = [i for i in mem if (xs[i] >= mx) == bool(r) and (ys[i] >= my) == bool(d)]
            if part:
                out.append([*box, part])
        return out

    while len(nodes) < n:
        can = [k for k, nd in enumerate(nodes) if splittable(nd)]
        if not can:
            break
        if len(nodes) + 3 * len(can) <= n:
            new = []
            for nd in nodes:
                new += kids(nd) if splittable(nd) else [nd]
            nodes = new
            continue
        count, done = len(nodes), {}
        for k in sorted(can, key=lambda k: (-len(nodes[k][4]), k)):
            done[k] = kids(nodes[k])
            count += len(done[k]) - 1
            if count >= n:
                break
        new = []
        for k, nd in enumerate(nodes):
            new += done.get(k, [nd])
        nodes = new
    winners = sorted((min(nd[4], key=lambda i: rank[i]) for nd in nodes), key=lambda i: rank[i])
    return ref_finish(winners, order, n)


def _cases(count, seed):
    rng = np.random.default_rng(seed)
    for c in range(count):
        m = int(rng.integers(2, 40))
        kind = c % 4
        if kind == 0:  # integer grid with duplicates
            pts = rng.integers(0, 12, (m, 2)).astype(float)
        elif kind == 1:  # a flat, wide box: many strips
            pts = np.c_[rng.uniform(0, 400, m), rng.uniform(0, 3, m)]
        elif kind == 2:  # clustered
            pts = np.r_[rng.normal(20, 2, (m // 2, 2)), rng.uniform(0, 100, (m - m // 2, 2))]
        else:  # half-integers on cell and cut boundaries
            pts = rng.integers(0, 8, (m, 2)) * 4.0 + 0.5 * rng.integers(0, 2, (m, 2))
        if c % 5 == 1:  # negative coordinates and far from the origin: the cell keys' offsets
            pts = pts - 50.0 if c % 2 else pts + 1000.0
        key = rng.integers(0, 5, m).astype(float) if c % 3 == 0 else rng.normal(size=m)
        tb = rng.normal(size=m) if c % 2 else None
        for n in sorted({1, int(rng.integers(1, m)), m - 1, m, 0}):
            yield pts, key, n, tb


def test_the_grid_matches_its_reference():
    for pts, key, n, tb in _cases(120, 1):
        for cell in (1, 5, 32):
            assert spreads.spread_select(pts, key, n, cell, tb).tolist() == ref_grid(pts, key, n, cell, tb)


def test_ssc_matches_its_reference():
    for pts, key, n, tb in _cases(120, 2):
        got = spreads.ssc_select(pts, key, n, 0, tb)
        assert got.tolist() == ref_ssc(pts, key, n, tb) and got.dtype == np.int64


def test_the_quadtree_matches_its_reference():
    for pts, key, n, tb in _cases(120, 3):
        got = spreads.quadtree_select(pts, key, n, 0, tb)
        assert got.tolist() == ref_quadtree(pts, key, n, tb) and got.dtype == np.int64


def test_survivors_refuse_a_side_of_zero():
    for half in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="^the square's half side must be > 0, got"):
            spreads._survivors(np.zeros(2), np.zeros(2), half, 1)
    assert spreads._survivors(np.array([0.0, 0.4, 2.0]), np.zeros(3), 0.5, 5) == [0, 2]


def test_rank_order_and_the_trivial_budgets():
    assert spreads.rank_order(np.array([1.0, 3.0, 3.0, 2.0])).tolist() == [1, 2, 3, 0]
    assert spreads.rank_order(np.array([1.0, 3.0, 3.0, 2.0]), np.array([0.0, 1.0, 5.0, 0.0])).tolist() == [2, 1, 3, 0]
    assert spreads.rank_order(np.array([[2.0], [1.0]])).tolist() == [0, 1]
    for fn in (spreads.ssc_select, spreads.quadtree_select):
        assert fn(np.zeros((3, 2)), np.ones(3), 0).tolist() == [] and fn(np.zeros((3, 2)), np.ones(3), 3).tolist() == [0, 1, 2]
        assert fn(np.zeros((3, 2)), np.ones(3), -1).dtype == np.int64
    assert spreads.spread_select(np.zeros((3, 2)), np.ones(3), 0).tolist() == []


@pytest.mark.parametrize("shape,n,cell", [((376, 1241), 150, 55), ((376, 1241), 3000, 12), ((10, 10), 100, 1),
                                          ((10, 10), 101, 1), ((4, 4), 1, 4), ((480, 640), 300, 32)])
def test_auto_cell_by_hand(shape, n, cell):
    """⌊√(H·W / n)⌋, at least 1: 376·1241/150 = 3110.6 → 55; /3000 → 155.5 → 12; 100/100 → 1;
    fewer pixels than keypoints → 1; 16/1 → 4; 307200/300 = 1024 → 32."""
    assert spreads.auto_cell(shape, n) == cell


def test_auto_cell_refuses_empty_shapes_and_counts():
    for shape, n in (((0, 10), 5), ((10, 0), 5), ((10, 10), 0)):
        with pytest.raises(ValueError, match="^auto_cell needs a positive image shape and count, got"):
            spreads.auto_cell(shape, n)


def test_auto_cell_of_thin_and_colour_shapes():
    assert spreads.auto_cell((1, 400), 4) == 10 and spreads.auto_cell((400, 1), 4) == 10
    assert spreads.auto_cell((376, 1241, 3), 150) == 55  # an image's full shape: H, W read


def test_empty_and_column_inputs_keep_their_types():
    assert spreads.spread_select(np.zeros((3, 2)), np.ones(3), 0).dtype == np.int64
    key, tb = np.array([1.0, 1.0, 2.0]), np.array([0.0, 5.0, 0.0])
    assert spreads.rank_order(key, tb.reshape(3, 1)).tolist() == spreads.rank_order(key, tb).tolist() == [2, 1, 0]


def _chebyshev_min(pts):
    pts = np.asarray(pts, float)
    if len(pts) < 2:
        return math.inf
    d = np.max(np.abs(pts[:, None, :] - pts[None, :, :]), axis=2)
    return float(d[~np.eye(len(pts), dtype=bool)].min())


@pytest.mark.parametrize("seed", range(4))
def test_ssc_takes_exactly_n_from_one_covering(seed):
    """Issue #47 item 8, on seeded random sets (uniform, clustered, integer grids with
    duplicates): exactly n indices, the same on a second call; every pair of the returned
    points is at least side/2 apart (Chebyshev), side = where the search ends, and the covering
    at side + 1 keeps fewer than n. Failed before: the top-up to n from a second covering (side
    lo after side hi) added points within lo/2 of a kept one."""
    rng = np.random.default_rng(100 + seed)
    checked = 0
    for c in range(40):
        m = int(rng.integers(5, 90))
        kind = c % 3
        if kind == 0:
            pts = rng.uniform(0, 640, (m, 2))
        elif kind == 1:
            centres = rng.uniform(0, 400, (3, 2))
            pts = centres[rng.integers(0, 3, m)] + rng.normal(0, 6, (m, 2))
        else:
            pts = rng.integers(0, 30, (m, 2)).astype(float)
        key = rng.normal(size=m) if c % 2 else rng.integers(0, 4, m).astype(float)
        tb = rng.normal(size=m) if c % 4 == 1 else None
        for n in sorted({1, 2, int(rng.integers(1, m)), m // 3 + 1, m - 1}):
            got = spreads.ssc_select(pts, key, n, 0, tb)
            assert len(got) == n == len(set(got.tolist())) and got.dtype == np.int64
            assert np.array_equal(got, spreads.ssc_select(pts, key, n, 0, tb))
            side = ref_ssc_side(pts, key, n, tb)
            assert _chebyshev_min(pts[got]) >= side / 2, (c, n, side)
            order = ref_order(key, tb)
            ranked = [tuple(pts[i]) for i in order]
            if n > 1:
                assert len(ref_survivors(ranked, (side + 1) / 2, n)) < n
            assert got.tolist() == sorted(order[k] for k in ref_survivors(ranked, side / 2, n)[:n])
            checked += side > 0
    assert checked > 100  # most cases end at a side > 0: the spacing says something
