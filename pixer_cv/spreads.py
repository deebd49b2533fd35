"""Spreads: how a ranked budget of keypoints is spread over the image (:data:`LAYOUTS`).

Every layout takes candidates ranked by a key (higher first; ties by a tiebreak, higher
first, then by input order) and returns **exactly** ``min(n, N)`` distinct indices:

* ``grid`` — round-robin over ``cell``-px cells (:func:`spread_select`, the ``spread`` policy
  and control): round r takes the r-th best point of every cell, best cells first;
* ``ssc`` — suppression via square covering (Bailo et al. 2018, re-implemented from the paper's
  description): greedy covering by squares around the strongest points, the square's side found
  by binary search for a covering with at least n survivors, of which the n best are kept — all
  from one covering, so they keep its spacing (:func:`ssc_select`);
* ``quadtree`` — ORB-SLAM's keypoint distribution: nodes split in four until there are about
  n of them, the best point of each node kept (:func:`quadtree_select`); all candidates in one
  tree, whatever their pyramid level (ORB-SLAM distributes each level separately).

SSC and the quadtree work on the candidates' bounding box (not every caller knows the image
size; a detector's candidates span its detection region, as ORB-SLAM's border-cropped image).
Points are (x, y) float pixel positions.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from .registry import Registry

Layout = Callable[[np.ndarray, np.ndarray, int, int, Optional[np.ndarray]], np.ndarray]
"""``fn(points (N, 2) float, key (N,) float, n, cell, tiebreak (N,) or None)`` → sorted int64
indices (``min(n, N)`` of them). ``cell`` is read by the grid only."""


def rank_order(key: np.ndarray, tiebreak: Optional[np.ndarray] = None) -> np.ndarray:
    """Indices best first: ``key`` descending, ties by ``tiebreak`` descending, then input order
    (= ``np.lexsort((-tiebreak, -key))``, as two stable sorts: ~4× faster at N = 4000)."""
    neg = -np.asarray(key, np.float64).reshape(-1)
    if tiebreak is None:
        return np.argsort(neg, kind="stable")
    order = np.argsort(-np.asarray(tiebreak, np.float64).reshape(-1), kind="stable")
    return order[np.argsort(neg[order], kind="stable")]


def spread_select(points: np.ndarray, score: np.ndarray, n: int, cell: int = 32,
                  tiebreak: Optional[np.ndarray] = None) -> np.ndarray:
    """Indices (sorted) of at most ``n`` points ranked by ``score`` and spread over a grid.

    Cells of ``cell`` × ``cell`` px are visited round-robin: round r takes the r-th best point
    of every cell, best cells first, so a budget does not clump where the score is highest.

    Args:
        points: (N, 2) float (x, y).
        score: (N,) float, higher is better.
        n: how many to keep.
        cell: grid cell size in pixels.
        tiebreak: (N,) float, higher first among equal scores (e.g. detector response).
    """
    m = len(points)
    if n >= m:
        return np.arange(m)
    order = rank_order(score, tiebreak)
    cx = (points[order, 0] // cell).astype(np.int64)
    cy = (points[order, 1] // cell).astype(np.int64)
    cells = cy * 1_000_003 + cx
    # rank of each point within its cell (0 = best) = the round it is taken in
    idx = np.arange(m, dtype=np.int64)
    by_cell = np.argsort(cells, kind="stable")  # groups cells, keeps score order inside each
    sorted_cells = cells[by_cell]
    starts = np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]])
    first = np.repeat(starts, np.diff(np.r_[starts, m]))
    rank = np.empty(m, np.int64)
    rank[by_cell] = idx - first
    k = max(int(n), 0)
    if k == 0:
        return np.zeros(0, np.int64)
    # the k first by round, then by score: keys are unique, so the set is, and it is returned sorted
    pick = np.argpartition(rank * m + idx, k - 1)[:k]
    return np.sort(order[pick])


def auto_cell(shape: Tuple[int, int], n: int) -> int:
    """The grid cell that adapts to the count: ⌊√(H·W / n)⌋ px (at least 1), so the grid has
    at least ``n`` cells (⌈W/c⌉·⌈H/c⌉ ≥ H·W/c² ≥ n) and round 0 alone can spread the budget."""
    h, w = (int(v) for v in shape[:2])
    if h <= 0 or w <= 0 or int(n) <= 0:
        raise ValueError(f"auto_cell needs a positive image shape and count, got {shape}, {n}")
    return max(1, math.isqrt(h * w // int(n)) if h * w >= int(n) else 1)


def _nothing_to_choose(m: int, n: int) -> Optional[np.ndarray]:
    """All ``m`` indices when ``n ≥ m``, none when ``n ≤ 0``, else None (a choice to make)."""
    if int(n) >= m:
        return np.arange(m, dtype=np.int64)
    return np.zeros(0, np.int64) if int(n) <= 0 else None


def _finish(first: List[int], order: np.ndarray, n: int) -> np.ndarray:
    """The exact-n finish shared by SSC and the quadtree: the ``first`` choices (indices, best
    first) cut to ``n``, filled up to ``n`` from the rest of ``order`` (best first)."""
    chosen = list(first[:n])
    if len(chosen) < n:
        taken = np.zeros(len(order), bool)
        taken[chosen] = True
        chosen += [int(i) for i in order if not taken[i]][: n - len(chosen)]
    return np.sort(np.asarray(chosen, np.int64))


def _survivors(xs: np.ndarray, ys: np.ndarray, half: float, limit: int) -> List[int]:
    """Greedy square covering of points already in rank order: a point survives unless an
    earlier survivor lies within Chebyshev distance < ``half`` (the open square of side
    2·``half`` around it); stops once ``limit`` + 1 survive (enough to say "too many").

    Survivors are bucketed in ``half``-px cells: two survivors are ≥ ``half`` apart, so a cell
    holds at most one, a point in a survivor's cell is covered, and only the 8 neighbouring
    cells need a distance check."""
    if not half > 0:  # ssc_select's sides are >= 1 (the side 0 is its "all points" start)
        raise ValueError(f"the square's half side must be > 0, got {half}")
    cx, cy = np.floor(xs / half).astype(np.int64), np.floor(ys / half).astype(np.int64)
    rows = int(cy.max() - cy.min()) + 3
    keys = ((cx - cx.min() + 1) * rows + (cy - cy.min() + 1)).tolist()
    near = [dx * rows + dy for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    px, py = xs.tolist(), ys.tolist()
    grid: Dict[int, int] = {}
    out: List[int] = []
    for k, key in enumerate(keys):
        if key in grid:
            continue
        x, y = px[k], py[k]
        for d in near:
            s = grid.get(key + d)
            if s is not None and abs(px[s] - x) < half and abs(py[s] - y) < half:
                break
        else:
            out.append(k)
            grid[key] = k
            if len(out) > limit:
                break
    return out


def ssc_select(points: np.ndarray, key: np.ndarray, n: int, cell: int = 0,
               tiebreak: Optional[np.ndarray] = None) -> np.ndarray:
    """Suppression via square covering: exactly ``min(n, N)`` indices (sorted), all survivors
    of **one** covering.

    The candidates, in rank order (:func:`rank_order`), are covered greedily by open squares
    of side ``s`` around the survivors (a point within Chebyshev distance < s/2 of an earlier
    survivor is suppressed), so the survivors of one covering are pairwise at least s/2 apart.
    A binary search over integer sides s ∈ [0, ⌊2·extent⌋ + 1] (extent = the larger side of
    the candidates' bounding box; s = 0 keeps all N > n, the top keeps one) keeps the
    invariant survivors(lo) ≥ n > survivors(hi) and ends with hi − lo = 1.

    **Exact n from one covering:** the n best (in rank order) of the survivors at side lo —
    every pair of the returned points is at least lo/2 apart (Chebyshev), and the covering at
    side lo + 1 keeps fewer than n. (n = 1: the top side's single survivor, the best point.)
    Nothing is topped up from a second covering, where an added point could sit next to a kept
    one. The greedy count need not fall monotonically with the side: lo is where this search
    ends, not necessarily the largest side with n survivors.
    """
    done = _nothing_to_choose(len(points), n)
    if done is not None:
        return done
    pts, order = np.asarray(points, np.float64).reshape(-1, 2), rank_order(key, tiebreak)
    n, xs, ys = int(n), pts[order, 0], pts[order, 1]
    extent = float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1])))
    lo, hi = 0, int(math.floor(2.0 * extent)) + 1
    # _survivors(…, n − 1) stops at the n-th survivor: the covering's n best, or fewer than n
    kept = _survivors(xs, ys, hi / 2.0, n - 1)  # the top side: one survivor, the best point
    if len(kept) < n:
        kept = list(range(n))  # side 0: every candidate survives; its n best in rank order
        while hi - lo > 1:
            mid = (lo + hi) // 2
            at_mid = _survivors(xs, ys, mid / 2.0, n - 1)
            if len(at_mid) >= n:
                lo, kept = mid, at_mid
            else:
                hi = mid
    return np.sort(order[np.asarray(kept[:n], np.int64)])


def quadtree_select(points: np.ndarray, key: np.ndarray, n: int, cell: int = 0,
                    tiebreak: Optional[np.ndarray] = None) -> np.ndarray:
    """ORB-SLAM's quadtree distribution: exactly ``min(n, N)`` indices (sorted).

    **All pyramid levels pooled:** the candidates are distributed together, in one tree over
    their bounding box, whatever the octave each was detected at. ORB-SLAM distributes per
    level — each pyramid level's keypoints in their own tree, with that level's share of the
    budget — so this is its distribution rule, not its per-level allocation.

    * Initial nodes: the candidates' bounding box cut into ``max(1, min(n, ⌊W / max(H, 1) + ½⌋))``
      equal vertical strips (W, H its sides in px — by aspect ratio, as ORB-SLAM; never more
      strips than n, which a flat box would otherwise give; a point on a boundary between two
      strips goes right, the last strip keeps the box's right edge); empty nodes are dropped.
    * A node **can split** when it holds more than one point and they are not all at one
      position; a split cuts it at its centre into four children (a point on a cut goes
      right / down), empty children dropped, the children taking the parent's place in the
      node list (order: top-left, top-right, bottom-left, bottom-right).
    * While there are fewer than ``n`` nodes and some can split: if splitting every splittable
      node could overshoot (nodes + 3 · splittable > n), nodes are split one at a time, most
      points first (ties: earlier in the list), until there are ``n``; else all split at once.
    * Each node keeps its best point (rank order, :func:`rank_order`).

    **Exact-n finish:** more than ``n`` nodes (the last split overshot) → the ``n`` best node
    winners in rank order; fewer (only when points share positions) → the winners, then the
    other candidates in rank order until ``n``.
    """
    done = _nothing_to_choose(len(points), n)
    if done is not None:
        return done
    pts, order = np.asarray(points, np.float64).reshape(-1, 2), rank_order(key, tiebreak)
    m, n = len(pts), int(n)
    rank = np.empty(m, np.int64)
    rank[order] = np.arange(m)
    x, y = pts[:, 0], pts[:, 1]
    x0, x1, y0, y1 = float(x.min()), float(x.max()), float(y.min()), float(y.max())
    n_init = max(1, min(n, int(math.floor((x1 - x0) / max(y1 - y0, 1.0) + 0.5))))
    width = (x1 - x0) / n_init
    strip = np.zeros(m, np.int64) if n_init == 1 else np.minimum(
        ((x - x0) // width).astype(np.int64), n_init - 1)
    Node = Tuple[float, float, float, float, np.ndarray]  # x_lo, x_hi, y_lo, y_hi, members
    nodes: List[Node] = []
    for k in range(n_init):
        members = np.flatnonzero(strip == k)
        if len(members):
            nodes.append((x0 + k * width, x1 if k == n_init - 1 else x0 + (k + 1) * width, y0, y1, members))

    def can_split(node: Node) -> bool:
        mem = node[4]
        return len(mem) > 1 and bool(np.ptp(x[mem]) > 0 or np.ptp(y[mem]) > 0)

    def children(node: Node) -> List[Node]:
        xl, xh, yl, yh, mem = node
        mx, my = (xl + xh) / 2.0, (yl + yh) / 2.0
        right, down = x[mem] >= mx, y[mem] >= my
        out = []
        for (r, d), box in (((False, False), (xl, mx, yl, my)), ((True, False), (mx, xh, yl, my)),
                            ((False, True), (xl, mx, my, yh)), ((True, True), (mx, xh, my, yh))):
            part = mem[(right == r) & (down == d)]
            if len(part):
                out.append((*box, part))
        return out

    while len(nodes) < n:
        splittable = [k for k, node in enumerate(nodes) if can_split(node)]
        if not splittable:
            break
        if len(nodes) + 3 * len(splittable) <= n:
            nodes = [c for node in nodes for c in (children(node) if can_split(node) else [node])]
            continue
        grown, split = len(nodes), {}
        for k in sorted(splittable, key=lambda k: (-len(nodes[k][4]), k)):  # most points first
            split[k] = children(nodes[k])
            grown += len(split[k]) - 1
            if grown >= n:
                break
        nodes = [c for k, node in enumerate(nodes) for c in split.get(k, [node])]
    winners = sorted((int(node[4][np.argmin(rank[node[4]])]) for node in nodes), key=lambda i: rank[i])
    return _finish(winners, order, n)


LAYOUTS: Registry[Layout] = Registry("layout")
"""The spreads by name: ``grid``, ``ssc``, ``quadtree``."""
for _name, _fn in (("grid", spread_select), ("ssc", ssc_select), ("quadtree", quadtree_select)):
    LAYOUTS.register(_name, _fn)
