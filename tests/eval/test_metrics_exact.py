"""Exact values of the trajectory metrics on small inputs derived by hand (issue #23).

Every expected number is worked out in the comments from the definitions (Umeyama 1991, the
RMSE of camera-centre distances, the RPE of ``pixer_cv.eval.metrics``), not taken from a run.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv.eval.metrics import (
    align_trajectory,
    ate_rmse,
    rpe,
    trajectory_length,
    umeyama_alignment,
)


def _rz(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                     [0.0, 0.0, 1.0]])


def _pose(R: np.ndarray, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


# Six points on the axes: (±1, 0, 0), (0, ±2, 0), (0, 0, ±3), offset by MU_S.
AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 2, 0], [0, -2, 0], [0, 0, 3], [0, 0, -3]], float)
MU_S = np.array([1.0, 2.0, 3.0])
MU_D = np.array([10.0, -5.0, 2.0])
MIRROR = np.diag([1.0, 1.0, -1.0])  # a reflection: no rotation reproduces it


def test_umeyama_sim3_of_a_reflected_set_closed_form():
    """dst = mirror(src): the best proper rotation and its scale, by hand.

    Centred src x_i; Σ_s = Σ x xᵀ / 6 = diag(2, 8, 18) / 6 = diag(1/3, 4/3, 3), var_s = 14/3.
    cov = Σ (M x)(x)ᵀ / 6 = M Σ_s = diag(1/3, 4/3, −3): singular values D = (3, 4/3, 1/3), and
    det(U)·det(V) = −1, so S = diag(1, 1, −1) flips the *smallest* (the x axis):
    R = U S Vᵀ = diag(−1, 1, −1) (180° about y), s = tr(D S) / var_s = (3 + 4/3 − 1/3)/(14/3)
    = 4 · 3/14 = 6/7 (the plain sum of singular values would give (14/3)/(14/3) = 1),
    t = μ_d − s R μ_s.
    """
    src = AXES + MU_S
    dst = AXES @ MIRROR.T + MU_D
    R, t, s = umeyama_alignment(src, dst, with_scale=True)
    assert np.allclose(R, np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    assert s == pytest.approx(6.0 / 7.0, abs=1e-12)
    assert np.allclose(t, MU_D - 6.0 / 7.0 * np.diag([-1.0, 1.0, -1.0]) @ MU_S, atol=1e-12)
    # Residuals of s·R·x against M·x: x points |−6/7 − 1| = 13/7, y points |12/7 − 2| = 2/7,
    # z points |−18/7 + 3| = 3/7 → RMSE² = (2·169 + 2·4 + 2·9) / (6·49) = 182/294 = 26/21,
    # which is also Umeyama's residual var_d − tr(DS)²/var_s = 14/3 − 16·3/14 = 26/21.
    assert ate_rmse(src, dst, align=True, with_scale=True) == pytest.approx(math.sqrt(26 / 21), abs=1e-12)


def test_umeyama_se3_of_a_reflected_set_closed_form():
    """Same sets without scale: s = 1, the same R; residual var_s + var_d − 2 tr(DS) =
    14/3 + 14/3 − 2·4 = 4/3 (by hand: the two x points are off by 2, the others exact:
    (2·4)/6 = 4/3)."""
    src = AXES + MU_S
    dst = AXES @ MIRROR.T + MU_D
    R, t, s = umeyama_alignment(src, dst, with_scale=False)
    assert s == 1.0
    assert np.allclose(R, np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    assert np.allclose(t, MU_D - np.diag([-1.0, 1.0, -1.0]) @ MU_S, atol=1e-12)  # μ_d − R μ_s
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert ate_rmse(src, dst, align=True) == pytest.approx(math.sqrt(4 / 3), abs=1e-12)


def test_umeyama_recovers_an_exact_similarity():
    """dst = 2.5 · Rz(90°) · src + (1, −2, 0.5) exactly: s = 2.5, R = Rz(90°), ATE 0."""
    src = AXES + MU_S
    R0, t0 = _rz(90.0), np.array([1.0, -2.0, 0.5])
    dst = 2.5 * src @ R0.T + t0
    R, t, s = umeyama_alignment(src, dst, with_scale=True)
    assert s == pytest.approx(2.5, abs=1e-12)
    assert np.allclose(R, R0, atol=1e-12) and np.allclose(t, t0, atol=1e-12)
    assert ate_rmse(src, dst, with_scale=True) == pytest.approx(0.0, abs=1e-12)
    # align_trajectory applies the same (R, t, s) to poses: rotations pre-multiplied by R.
    est = np.stack([_pose(np.eye(3), p) for p in src])
    gt = np.stack([_pose(R0, q) for q in dst])
    out = align_trajectory(est, gt, with_scale=True)
    assert np.allclose(out[:, :3, 3], dst, atol=1e-12)
    assert np.allclose(out[:, :3, :3], R0, atol=1e-12)


def test_ate_rmse_without_alignment_is_the_rms_distance():
    """Distances 3 (a 3-4-5 pair: (0,0,0)→(0,3,0)) and 4 → √((9 + 16)/2) = √12.5, not the mean
    distance 3.5; 0 for identical trajectories."""
    gt = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    est = np.array([[0.0, 3, 0], [1.0, 0, 4]])
    assert ate_rmse(est, gt, align=False) == pytest.approx(math.sqrt(12.5), abs=1e-12)
    assert ate_rmse(gt, gt, align=False) == 0.0
    with pytest.raises(ValueError):
        ate_rmse(est, gt[:1], align=False)


def test_trajectory_length_sums_the_steps():
    """(0,0,0) → (3,4,0) → (3,4,12): steps 5 and 12 → 17 (the end-to-end distance is 13);
    one pose → 0."""
    p = np.array([[0.0, 0, 0], [3.0, 4, 0], [3.0, 4, 12]])
    assert trajectory_length(p) == pytest.approx(17.0, abs=1e-12)
    assert trajectory_length(np.stack([_pose(np.eye(3), q) for q in p])) == pytest.approx(17.0)
    assert trajectory_length(p[:1]) == 0.0


# --------------------------------------------------------------------------- RPE
def _rpe_fixture():
    """Five frames. GT: identity rotations, centres x = 0, 1, 2, 2.15, 7.15 (steps 1, 1, 0.15, 5).
    Estimate: step 0 along +x (right direction), frame 2 *skipped* (same pose as frame 1: no
    motion, no direction), step 2 along +y (90° off), step 3 along +x with frame 4 rotated by
    Rz(30°) (rotation error 30° on that pair)."""
    gt_c = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (2.15, 0, 0), (7.15, 0, 0)]
    gt = np.stack([_pose(np.eye(3), c) for c in gt_c])
    est_c = [(0, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0.15, 0), (6, 0.15, 0)]
    est = np.stack([_pose(np.eye(3), c) for c in est_c])
    est[4, :3, :3] = _rz(30.0)
    return est, gt


def test_rpe_exact_with_a_skipped_frame():
    """delta = 1. Rotation errors 0, 0, 0, 30 → mean 7.5°, 4 pairs. min_motion = 0.1 · median
    (1, 1, 0.15, 5) = 0.1 (the mean would be 0.17875 and drop the 0.15 step); direction pairs:
    0 (0°), 2 (90°), 3 (0°: frame 3 has an identity rotation, so the step is (5, 0, 0) in its
    frame) — pair 1 is the skipped frame (the estimate did not move) and has no direction:
    mean (0 + 90 + 0)/3 = 30°, 3 direction pairs."""
    est, gt = _rpe_fixture()
    r = rpe(est, gt)
    assert r.n_pairs == 4
    assert r.rot_deg == pytest.approx(7.5, abs=1e-9)
    assert r.n_dir_pairs == 3
    assert r.trans_dir_deg == pytest.approx(30.0, abs=1e-9)


def test_rpe_min_motion_is_strict():
    """min_motion = 1: steps of exactly 1.0 are not counted (n_g > min_motion), the 0.15 step
    neither; only pair 3 (0°) remains."""
    est, gt = _rpe_fixture()
    r = rpe(est, gt, min_motion=1.0)
    assert r.n_dir_pairs == 1 and r.trans_dir_deg == pytest.approx(0.0, abs=1e-9)
    assert r.n_pairs == 4 and r.rot_deg == pytest.approx(7.5, abs=1e-9)


def test_rpe_delta_two():
    """delta = 2: pairs (0,2), (1,3), (2,4). Estimated relative motions in frame i: (1, 0, 0),
    (0, 0.15, 0), (5, 0.15, 0) with Rz(30°); GT: (2, 0, 0), (1.15, 0, 0), (5.15, 0, 0).
    Rotation errors 0, 0, 30 → 10°. min_motion = 0.1 · median(2, 1.15, 5.15) = 0.2: all three
    count; directions 0°, 90°, atan(0.15/5) → mean (90 + atan(0.03)·180/π)/3."""
    est, gt = _rpe_fixture()
    r = rpe(est, gt, delta=2)
    assert r.n_pairs == 3 and r.rot_deg == pytest.approx(10.0, abs=1e-9)
    assert r.n_dir_pairs == 3
    assert r.trans_dir_deg == pytest.approx((90.0 + math.degrees(math.atan(0.03))) / 3, abs=1e-9)


def test_rpe_too_short_and_all_static():
    """N ≤ delta → no pairs (NaN); an estimate that never moved has no direction pair."""
    est, gt = _rpe_fixture()
    r = rpe(est[:2], gt[:2], delta=2)
    assert (r.n_pairs, r.n_dir_pairs) == (0, 0) and math.isnan(r.rot_deg)
    still = np.repeat(est[:1], 5, axis=0)
    r = rpe(still, gt)
    assert r.n_pairs == 4 and r.rot_deg == pytest.approx(0.0, abs=1e-9)
    assert r.n_dir_pairs == 0 and math.isnan(r.trans_dir_deg)


def test_rotation_angle_of_a_slightly_non_orthonormal_matrix():
    """KITTI stores poses with 9 digits: rotations ~2e-7 off orthonormal. At 0.2° the trace
    formula turns that into ~0.01° of error; the nearest rotation's angle stays exact."""
    import math

    from pixer_cv.eval.metrics import nearest_rotation, rotation_angle_deg, se3_inverse

    a = math.radians(0.2)
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])
    bent = R + np.diag([3e-7, 3e-7, 3e-7])
    trace_formula = math.degrees(math.acos((np.trace(bent) - 1) / 2))
    assert abs(trace_formula - 0.2) > 5e-3
    assert rotation_angle_deg(bent) == pytest.approx(0.2, abs=1e-6)  # 6e-8° here
    assert np.allclose(nearest_rotation(bent), R, atol=1e-9)
    assert rotation_angle_deg(np.diag([1.0, -1, -1])) == pytest.approx(180.0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [1.0, 2.0, 3.0]
    assert np.allclose(se3_inverse(T) @ T, np.eye(4), atol=1e-15)
    assert np.allclose(se3_inverse(T)[:3, 3], -R.T @ [1.0, 2.0, 3.0])
