"""Trajectory files (issue #41 items 3-4): every branch of rotation → quaternion on large
rotations, bit-exact round trips, and a ground truth that is rewritten when it changes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv.eval.trajectory_io import kitti_text, rotation_to_quaternion, save_run, tum_text


def _axis_angle(axis, deg):
    """Rodrigues' rotation and the quaternion (x, y, z, w) = (sin(θ/2)·a, cos(θ/2)), w ≥ 0."""
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    th = math.radians(deg)
    Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + math.sin(th) * Kx + (1 - math.cos(th)) * Kx @ Kx
    q = np.r_[math.sin(th / 2) * a, math.cos(th / 2)]
    return R, q


@pytest.mark.parametrize("axis,deg,branch", [
    ((0.2, -0.3, 0.5), 40.0, 0),      # trace largest
    ((0.9, 0.3, -0.2), 170.0, 1),     # R00 largest
    ((-0.25, 0.9, 0.35), 160.0, 2),   # R11 largest
    ((0.3, -0.2, 0.95), 175.0, 3),    # R22 largest
    ((-0.9, 0.3, 0.2), 170.0, 1),     # the same branches with other signs
    ((0.25, -0.9, 0.35), 200.0, 2),   # > 180°: w < 0 before the sign fix
    ((-0.3, -0.2, -0.95), 150.0, 3),
])
def test_every_branch_on_large_rotations(axis, deg, branch):
    R, q = _axis_angle(axis, deg)
    assert int(np.argmax([np.trace(R), R[0, 0], R[1, 1], R[2, 2]])) == branch
    expected = -q if q[3] < 0 else q
    np.testing.assert_allclose(rotation_to_quaternion(R), expected, atol=1e-12)


def test_the_text_round_trips_bit_exactly():
    rng = np.random.default_rng(4)
    poses = np.tile(np.eye(4), (5, 1, 1))
    for k in range(5):
        poses[k, :3, :3] = _axis_angle(rng.normal(size=3), rng.uniform(0, 180))[0]
        poses[k, :3, 3] = rng.normal(size=3) * 1e3 + 1 / 3
    back = np.array([[float(v) for v in line.split()] for line in kitti_text(poses).splitlines()])
    assert np.array_equal(back, poses[:, :3, :4].reshape(5, 12))
    ts = np.array([0.1, 0.2, 1 / 3, 1e4 + 1e-6, 1e4 + 2e-6])
    rows = np.array([[float(v) for v in line.split()] for line in tum_text(ts, poses).splitlines()])
    assert np.array_equal(rows[:, 0], ts) and np.array_equal(rows[:, 1:4], poses[:, :3, 3])
    assert np.array_equal(rows[:, 4:], np.array([rotation_to_quaternion(T[:3, :3]) for T in poses]))


def test_a_changed_ground_truth_is_rewritten(tmp_path):
    gt_a = np.tile(np.eye(4), (3, 1, 1))
    gt_b = gt_a.copy()
    gt_b[:, 0, 3] = [0.0, 1.0, 2.0]
    save_run(tmp_path, "s", np.arange(3.0), gt_a, gt_a, "A_bare_seed0")
    first = (tmp_path / "s" / "gt.kitti").stat().st_mtime_ns
    save_run(tmp_path, "s", np.arange(3.0), gt_a, gt_a, "A_bare_seed1")  # same GT: kept as is
    assert (tmp_path / "s" / "gt.kitti").stat().st_mtime_ns == first
    save_run(tmp_path, "s", np.arange(3.0), gt_b, gt_b, "A_bare_seed0")  # another cut
    assert (tmp_path / "s" / "gt.kitti").read_text() == kitti_text(gt_b)
    assert (tmp_path / "s" / "gt.tum").read_text() == tum_text(np.arange(3.0), gt_b)
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == [
        "A_bare_seed0.kitti", "A_bare_seed0.tum", "A_bare_seed1.kitti", "A_bare_seed1.tum", "gt.kitti", "gt.tum"]
