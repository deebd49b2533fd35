"""Exact training targets (issue #23): the mutual ground-truth correspondences between the two
output grids, and the SiLK keypoint target "the round trip i → nn12[i] → nn21[j] lands back on
the true match", with the loss values in closed form."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pixer_cv.training.losses import Correspondences, mutual_correspondences, silk_loss

# x' = x/2 (y unchanged): a zoom-out in x. Grid 2 × 4 (h × w), stride 1, offset 0: cell centre
# of (row y, col x) is pixel (x, y), flat index y·4 + x.
HALF_X = np.diag([0.5, 1.0, 1.0])


def test_mutual_correspondences_of_a_zoom_closed_form():
    """Forward: x → nearest(x/2) = floor(x/2 + 0.5): 0 → 0, 1 → 1 (0.5 rounds up), 2 → 1, 3 → 2.
    Backward (x' → 2x'): 0 → 0, 1 → 2, 2 → 4 (outside). Mutual: x = 0 ↔ 0 and x = 2 ↔ 1;
    x = 1 → 1 → 2 ≠ 1 and x = 3 → 2 → outside are not. In both rows:
    idx1 = [0, 2, 4, 6], idx2 = [0, 1, 4, 5]."""
    c = mutual_correspondences(HALF_X, (2, 4), 1, 0.0)
    assert c.idx1.tolist() == [0, 2, 4, 6]
    assert c.idx2.tolist() == [0, 1, 4, 5]
    assert c.idx1.dtype == torch.int64


def test_mutual_correspondences_of_a_one_cell_shift():
    """x' = x + 1 on a 1 × 4 grid: 0↔1, 1↔2, 2↔3 (3 maps outside)."""
    H = np.array([[1.0, 0, 1.0], [0, 1.0, 0], [0, 0, 1.0]])
    c = mutual_correspondences(H, (1, 4), 1, 0.0)
    assert c.idx1.tolist() == [0, 1, 2] and c.idx2.tolist() == [1, 2, 3]
    # stride 8, offset 3.5 (cell centres at 3.5, 11.5, ...), a shift by one cell (8 px): the same
    H8 = np.array([[1.0, 0, 8.0], [0, 1.0, 0], [0, 0, 1.0]])
    c = mutual_correspondences(H8, (1, 4), 8, 3.5)
    assert c.idx1.tolist() == [0, 1, 2] and c.idx2.tolist() == [1, 2, 3]


def test_mutual_correspondences_respect_each_views_validity():
    """valid1 (view 1's pixels) drops cell (row 0, x 2) on view 1's side: pair 2 ↔ 1 goes.
    valid2 (view 2's pixels) drops cell (row 1, x 0) on view 2's side: pair 4 ↔ 4 goes.
    The masks are asymmetric on purpose: the same pixel in the other view changes nothing."""
    valid1 = np.ones((2, 4), bool)
    valid1[0, 2] = False
    valid2 = np.ones((2, 4), bool)
    valid2[1, 0] = False
    c = mutual_correspondences(HALF_X, (2, 4), 1, 0.0, valid1, valid2)
    assert c.idx1.tolist() == [0, 6] and c.idx2.tolist() == [0, 5]
    # swapped: view 1 loses (row 1, x 0) = cell 4 (its pair 4 ↔ 4); view 2 loses (row 0,
    # x 2) = cell 2, which no pair uses → [0, 2, 6] ↔ [0, 1, 5]
    c = mutual_correspondences(HALF_X, (2, 4), 1, 0.0, valid2, valid1)
    assert c.idx1.tolist() == [0, 2, 6] and c.idx2.tolist() == [0, 1, 5]


def _loss_inputs(logit=2.0):
    """Two cells per view (h = 1, w = 2), D = 2. View 1: a = (1, 0), b = (0, 1); view 2:
    a' = (1, 0), c = (cos 30°, sin 30°). Correspondences 0 ↔ 0 and 1 ↔ 1.
    nn12: a → a' (1 > 0.866), b → c (0.5 > 0); nn21: a' → a (1 > 0), c → a (0.866 > 0.5).
    Round trips: 0 → 0 → 0 ✓ (target 1); 1 → 1 → 0 ✗ (target 0: one-sided it would be 1)."""
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    d1 = torch.tensor([[1.0, 0.0], [0.0, 1.0]], dtype=torch.float64).T.reshape(2, 1, 2)
    d2 = torch.tensor([[1.0, 0.0], [c30, s30]], dtype=torch.float64).T.reshape(2, 1, 2)
    l1 = torch.full((1, 1, 2), logit, dtype=torch.float64)
    l2 = torch.full((1, 1, 2), logit, dtype=torch.float64)
    corr = Correspondences(torch.tensor([0, 1]), torch.tensor([0, 1]))
    return d1, d2, l1, l2, corr, c30, s30


def _softplus(x):
    return math.log1p(math.exp(x))


def _lse(*v):
    m = max(v)
    return m + math.log(sum(math.exp(x - m) for x in v))


def test_silk_keypoint_target_needs_the_round_trip():
    """Targets (1, 0), both logits 2: BCE(2, 1) = softplus(−2), BCE(2, 0) = softplus(2) →
    keypoint = (softplus(−2) + softplus(2))/2 per view, the same in both views;
    matched fraction = 1/2."""
    d1, d2, l1, l2, corr, _c30, _s30 = _loss_inputs()
    terms = silk_loss(d1, d2, l1, l2, corr, tau=0.1)
    assert terms.matched_fraction == 0.5
    assert float(terms.keypoint) == pytest_approx((_softplus(-2.0) + _softplus(2.0)) / 2)


def test_silk_descriptor_loss_closed_form():
    """τ = 0.1. Pair 0 ↔ 0: positive a·a'/τ = 10; row over view 2: lse(10, 10·0.866);
    column over view 1: lse(10, 0). Pair 1 ↔ 1: positive b·c/τ = 5; row lse(0, 5); column
    lse(10·0.866, 5). descriptor = mean over pairs of ((row − pos) + (col − pos))/2."""
    d1, d2, l1, l2, corr, c30, _s30 = _loss_inputs()
    terms = silk_loss(d1, d2, l1, l2, corr, tau=0.1, block=1)
    p0 = ((_lse(10, 10 * c30) - 10) + (_lse(10, 0) - 10)) / 2
    p1 = ((_lse(0, 5) - 5) + (_lse(10 * c30, 5) - 5)) / 2
    assert float(terms.descriptor) == pytest_approx((p0 + p1) / 2)
    assert float(terms.total) == pytest_approx((p0 + p1) / 2 + (_softplus(-2.0) + _softplus(2.0)) / 2)


def test_silk_loss_without_correspondences_is_zero():
    d1, d2, l1, l2, _, _, _ = _loss_inputs()
    none = Correspondences(torch.zeros(0, dtype=torch.int64), torch.zeros(0, dtype=torch.int64))
    terms = silk_loss(d1, d2, l1, l2, none)
    assert float(terms.descriptor) == 0.0 and float(terms.keypoint) == 0.0
    assert terms.matched_fraction == 0.0


def pytest_approx(x):
    """float32 precision: the target is a float32 tensor, so the BCE is computed in float32."""
    return pytest.approx(x, rel=1e-6, abs=1e-9)


def _one_pair(view1, view2):
    d1 = torch.tensor(view1, dtype=torch.float64).T.reshape(2, 1, 2)
    d2 = torch.tensor(view2, dtype=torch.float64).T.reshape(2, 1, 2)
    logit = torch.zeros((1, 1, 2), dtype=torch.float64)
    corr = Correspondences(torch.tensor([0]), torch.tensor([0]))
    return silk_loss(d1, d2, logit, logit.clone(), corr, tau=0.1).matched_fraction


def test_silk_keypoint_target_fails_when_either_direction_fails():
    """One true pair 0 ↔ 0. View 1: a = (1, 0), b = (−1, 0).
    Forward fails: view 2 x0 = (0.6, 0.8), x1 = (0.8, 0.6): nn12[a] = x1 (0.8 > 0.6) ≠ x0,
    while nn21[x0] = a (0.6 > −0.6) → target 0.
    Backward fails (views swapped): nn12 holds, nn21 does not → target 0.
    Both hold: x1 = (0.5, −0.866): nn12[a] = x0 (0.6 > 0.5), nn21[x0] = a → target 1."""
    a_b = [[1.0, 0.0], [-1.0, 0.0]]
    assert _one_pair(a_b, [[0.6, 0.8], [0.8, 0.6]]) == 0.0
    assert _one_pair([[0.6, 0.8], [0.8, 0.6]], a_b) == 0.0
    assert _one_pair(a_b, [[0.6, 0.8], [0.5, -0.866]]) == 1.0
