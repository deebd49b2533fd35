from __future__ import annotations

import numpy as np
import pytest

from pixer_cv.eval.metrics import (
    align_trajectory,
    ate_rmse,
    rotation_angle_deg,
    rpe,
    trajectory_length,
    umeyama_alignment,
)


def _rot(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.radians(deg)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * Kx + (1 - np.cos(a)) * Kx @ Kx


def _traj(n=40, seed=0):
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    for i in range(1, n):
        step = np.eye(4)
        step[:3, :3] = _rot(rng.normal(size=3), rng.uniform(0, 5))
        step[:3, 3] = rng.normal(size=3) * 0.3 + [0, 0, 1]
        T[i] = T[i - 1] @ step
    return T


@pytest.mark.parametrize("with_scale", [False, True])
def test_umeyama_recovers_known_transform(with_scale):
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3)) * 5
    R = _rot([1, 2, 3], 37)
    t = np.array([1.0, -2.0, 0.5])
    s = 2.5 if with_scale else 1.0
    dst = s * src @ R.T + t
    R2, t2, s2 = umeyama_alignment(src, dst, with_scale=with_scale)
    np.testing.assert_allclose(R2, R, atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    assert s2 == pytest.approx(s, rel=1e-9)
    assert np.linalg.det(R2) == pytest.approx(1.0)


def test_umeyama_reflection_guard():
    rng = np.random.default_rng(2)
    src = rng.normal(size=(30, 3))
    dst = src * np.array([1, 1, -1])  # a reflection: best proper rotation, det +1
    R, _, _ = umeyama_alignment(src, dst)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_ate_zero_for_identical_and_aligned():
    gt = _traj()
    assert ate_rmse(gt, gt) == pytest.approx(0.0, abs=1e-12)
    G = np.eye(4)
    G[:3, :3] = _rot([0, 1, 0], 30)
    G[:3, 3] = [5, 1, -3]
    moved = G @ gt
    assert ate_rmse(moved, gt) == pytest.approx(0.0, abs=1e-9)
    assert ate_rmse(moved, gt, align=False) > 1.0
    np.testing.assert_allclose(align_trajectory(moved, gt), gt, atol=1e-9)
    # Sim(3): scaled copy only aligns with scale
    scaled = gt.copy()
    scaled[:, :3, 3] *= 3.0
    assert ate_rmse(scaled, gt, with_scale=True) == pytest.approx(0.0, abs=1e-9)
    assert ate_rmse(scaled, gt) > 0.1


def test_ate_known_offset():
    gt = _traj()
    est = gt.copy()
    est[::2, 0, 3] += 0.1
    est[1::2, 0, 3] -= 0.1
    assert ate_rmse(est, gt, align=False) == pytest.approx(0.1)


def test_rpe_zero_and_known_rotation_error():
    gt = _traj()
    r = rpe(gt, gt)
    assert r.rot_deg == pytest.approx(0.0, abs=1e-6)
    assert r.trans_dir_deg == pytest.approx(0.0, abs=1e-5)
    assert r.n_pairs == len(gt) - 1
    # perturb every relative motion by a 1-degree rotation about the optical axis (no change
    # of relative translation direction)
    est = gt.copy()
    E = np.eye(4)
    E[:3, :3] = _rot([0, 0, 1], 1.0)
    for i in range(1, len(gt)):
        rel = np.linalg.inv(gt[i - 1]) @ gt[i]
        est[i] = est[i - 1] @ rel @ E
    r = rpe(est, gt)
    assert r.rot_deg == pytest.approx(1.0, abs=1e-6)
    assert r.trans_dir_deg == pytest.approx(0.0, abs=1e-5)


def test_rpe_direction_and_static_pairs():
    gt = np.tile(np.eye(4), (4, 1, 1))
    gt[1, :3, 3] = [0, 0, 1]
    gt[2, :3, 3] = [0, 0, 1]  # static pair: excluded from the direction error
    gt[3, :3, 3] = [0, 0, 2]
    est = gt.copy()
    est[3, :3, 3] = [1, 0, 1]  # 90 degrees off in the last step
    r = rpe(est, gt)
    assert r.n_dir_pairs == 2
    assert r.trans_dir_deg == pytest.approx(45.0)


def test_trajectory_length_and_angles():
    p = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1.0]])
    assert trajectory_length(p) == pytest.approx(6.0)
    assert rotation_angle_deg(_rot([1, 1, 0], 12.5)) == pytest.approx(12.5)
    with pytest.raises(ValueError):
        ate_rmse(np.zeros((3, 2)), np.zeros((3, 2)))
