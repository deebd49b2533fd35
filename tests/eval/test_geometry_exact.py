"""Closed-form values of the two-view geometry: the ground-truth fundamental matrix, the
Sampson distance, pose composition and baseline pairing (issue #23)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv.eval.match_quality import gt_fundamental, pairs_by_baseline, sampson_px
from pixer_cv.eval.core import RelativePose, compose_pose

FX, FY, CX, CY = 700.0, 500.0, 320.0, 240.0
K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])


def _pose(R, t):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _rx(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _rz(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def _stereo_F():
    """Reference camera at the origin, current camera 1 m along +x (no rotation):
    T_ref_cur = [I | e_x], so X_ref = X_cur + e_x and E = [e_x]× = [[0,0,0],[0,0,−1],[0,1,0]].
    With n = K⁻¹x: n_refᵀ E n_cur = n_ref · (e_x × n_cur) = n_ref · (0, −1, n_cur,y)
    = n_cur,y − n_ref,y = (y_cur − y_ref)/f_y, i.e. F = [[0,0,0],[0,0,−1/f_y],[0,1/f_y,0]]."""
    return gt_fundamental(np.eye(4), _pose(np.eye(3), [1.0, 0, 0]), K)


def test_gt_fundamental_of_a_horizontal_baseline_closed_form():
    F = _stereo_F()
    expect = np.array([[0, 0, 0], [0, 0, -1 / FY], [0, 1 / FY, 0]])
    assert np.allclose(F, expect, atol=1e-15)
    # (3, 4) poses are accepted and give the same matrix
    assert np.allclose(gt_fundamental(np.eye(4)[:3], _pose(np.eye(3), [1.0, 0, 0])[:3], K), expect)
    with pytest.raises(ValueError, match="same camera centre"):
        gt_fundamental(np.eye(4), _pose(_rz(10), [0, 0, 0]), K)


def test_gt_fundamental_orientation_with_rotation():
    """x_refᵀ F x_cur = 0 for true projections, with a rotated current camera — and not for
    the transposed convention (x_curᵀ F x_ref), which the rotation makes different."""
    T_ref = _pose(_rz(5.0), [0.2, -0.1, 0.0])
    T_cur = _pose(_rz(5.0) @ _rx(8.0), [1.2, 0.3, 0.4])
    F = gt_fundamental(T_ref, T_cur, K)
    X = np.array([[0.5, -0.3, 6.0], [-1.0, 0.8, 9.0], [2.0, 1.0, 12.0], [0.0, 0.0, 7.0],
                  [-2.0, -1.5, 8.0]])

    def project(T, Xw):
        Xc = (Xw - T[:3, 3]) @ T[:3, :3]     # world → camera (T is camera-to-world)
        x = Xc @ K.T
        return x[:, :2] / x[:, 2:]

    pr, pc = project(T_ref, X), project(T_cur, X)
    assert np.allclose(sampson_px(F, pr, pc), 0.0, atol=1e-7)
    assert sampson_px(F.T, pr, pc).max() > 1.0   # the other convention is wrong here


def test_sampson_distance_is_two_sided_closed_form():
    """For the horizontal-baseline F, a match off by d px vertically: numerator
    |y_cur − y_ref|/f_y = d/f_y; F·x_cur = (0, −1/f_y, y_cur/f_y) and Fᵀ·x_ref = (0, 1/f_y,
    −y_ref/f_y) contribute 1/f_y² each → Sampson = (d/f_y)/(√2/f_y) = d/√2 (each point moves
    d/2: √(2·(d/2)²)). The one-sided distance would be d. Horizontal offsets cost nothing."""
    F = _stereo_F()
    ref = np.array([[100.0, 50.0], [10.0, 400.0], [300.0, 200.0], [7.0, 7.0]])
    cur = np.array([[100.0, 51.0], [30.0, 397.0], [250.0, 200.0], [7.0, 7.0 + 1e-3]])
    d = sampson_px(F, ref, cur)
    assert d.dtype == np.float64 and d.shape == (4,)
    assert np.allclose(d, [1 / math.sqrt(2), 3 / math.sqrt(2), 0.0, 1e-3 / math.sqrt(2)],
                       rtol=1e-9, atol=1e-12)


def test_sampson_distance_scales_and_sign_invariance():
    """Sampson is invariant to F's scale and sign (F and −3F give the same distances)."""
    F = _stereo_F()
    ref = np.array([[100.0, 50.0], [10.0, 400.0]])
    cur = np.array([[120.0, 52.0], [30.0, 397.5]])
    expect = [2 / math.sqrt(2), 2.5 / math.sqrt(2)]
    assert np.allclose(sampson_px(F, ref, cur), expect, rtol=1e-9)
    assert np.allclose(sampson_px(-3.0 * F, ref, cur), expect, rtol=1e-9)


def test_compose_pose_closed_form():
    """T_wc_ref = [Rz(90°) | (1, 2, 3)], rel = [Rx(90°) | (1, 0, 0)], scale 2:
    centre = Rz(90°)·(2, 0, 0) + (1, 2, 3) = (0, 2, 0) + (1, 2, 3) = (1, 4, 3);
    rotation = Rz(90°)·Rx(90°). The relative pose itself is left unscaled."""
    T_ref = _pose(_rz(90.0), [1.0, 2.0, 3.0])
    rel = RelativePose(_rx(90.0), np.array([1.0, 0.0, 0.0]), np.ones(5, bool), 5)
    out = compose_pose(T_ref, rel, 2.0)
    assert np.allclose(out[:3, 3], [1.0, 4.0, 3.0], atol=1e-12)
    assert np.allclose(out[:3, :3], _rz(90.0) @ _rx(90.0), atol=1e-12)
    assert np.allclose(out[3], [0, 0, 0, 1])
    assert np.allclose(rel.t, [1.0, 0.0, 0.0]) and np.allclose(rel.T_ref_cur[:3, 3], [1, 0, 0])
    # scale 0.5 along a rotated reference: Rz(90°)·(0.5, 0, 0) = (0, 0.5, 0)
    assert np.allclose(compose_pose(T_ref, rel, 0.5)[:3, 3], [1.0, 2.5, 3.0], atol=1e-12)


# --------------------------------------------------------------------------- pairs_by_baseline
CENTRES = np.array([[0.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0], [1.5, 0, 0], [3.0, 0, 0]])


def test_pairs_by_baseline_counts_an_exact_baseline():
    """min_baseline 1.0 (distances exact in binary): i=0 → j=2 (exactly 1.0 counts: ≥);
    i=1 → j=3 (1.0); i=2 → j=4 (0.5 at j=3 is too short, 2.0 at j=4); i=3 → j=4 (1.5)."""
    assert pairs_by_baseline(CENTRES, 1.0) == [(0, 2), (1, 3), (2, 4), (3, 4)]
    assert pairs_by_baseline(CENTRES, 1.0, stride=2) == [(0, 2), (2, 4)]
    # just above 1.0: i=0 → j=3 (1.5), i=1 → j=4 (2.5), i=2 → j=4, i=3 → j=4
    assert pairs_by_baseline(CENTRES, 1.0 + 1e-9) == [(0, 3), (1, 4), (2, 4), (3, 4)]


def test_pairs_by_baseline_max_gap_is_inclusive():
    """max_gap = 2: j ∈ {i+1, i+2}. i=0 → j=2 (1.0); i=1 → j=3 (1.0); i=2 → j=4 (2.0, gap 2);
    max_gap = 1: only neighbours: 0.5, 0.5, 0.5, 1.5 → only (3, 4)."""
    assert pairs_by_baseline(CENTRES, 1.0, max_gap=2) == [(0, 2), (1, 3), (2, 4), (3, 4)]
    assert pairs_by_baseline(CENTRES, 1.0, max_gap=1) == [(3, 4)]
    # min_baseline 2.0, max_gap 2: i=0: 0.5, 1.0 → none; i=1: 1.0, 1.0 → none; i=2: j=4 (2.0)
    assert pairs_by_baseline(CENTRES, 2.0, max_gap=2) == [(2, 4)]
    for bad in ({"min_baseline": 0.0}, {"min_baseline": 1.0, "stride": 0},
                {"min_baseline": 1.0, "max_gap": 0}):
        with pytest.raises(ValueError):
            pairs_by_baseline(CENTRES, **bad)
