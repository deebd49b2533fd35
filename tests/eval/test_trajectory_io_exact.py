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


@pytest.mark.parametrize("axis,deg", [
    ((0.0, 0.3, 0.95), 100.0), ((0.0, 0.95, 0.3), 170.0), ((0.0, 0.7, -0.7), 179.0),
    ((0.3, 0.0, 0.95), 120.0), ((0.95, 0.0, 0.3), 175.0), ((-0.6, 0.0, 0.8), 179.0),
    ((0.3, 0.95, 0.0), 170.0), ((0.95, 0.3, 0.0), 160.0), ((0.8, -0.6, 0.0), 179.0),
    ((1.0, 0.0, 0.0), 180.0), ((0.0, 1.0, 0.0), 180.0), ((0.0, 0.0, 1.0), 180.0),
])
def test_axes_in_a_coordinate_plane(axis, deg):
    """One quaternion component exactly 0: a branch chosen by the wrong diagonal entry would
    divide by 4·0 (nan) or lose the sign; every branch must be the largest one's."""
    R, q = _axis_angle(axis, deg)
    got = rotation_to_quaternion(R)
    expected = -q if q[3] < 0 else q
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_a_slightly_scaled_rotation_still_gives_a_unit_quaternion():
    """KITTI's 9-digit rotations are not exactly orthonormal: the result is normalised."""
    R, q = _axis_angle((0.2, -0.3, 0.5), 40.0)
    got = rotation_to_quaternion(1.02 * R)
    assert abs(np.linalg.norm(got) - 1.0) < 1e-12
    np.testing.assert_allclose(got, q, atol=2e-2)


def test_pose_shapes_and_messages():
    from pixer_cv.eval.trajectory_io import run_name

    for bad in (np.zeros((2, 5, 5)), np.zeros((2, 3, 5)), np.zeros((2, 4, 3)), np.zeros((4, 4))):
        with pytest.raises(ValueError, match=r"poses must be \(N, 4, 4\) or \(N, 3, 4\), got"):
            kitti_text(bad)
    three_by_four = np.tile(np.eye(4)[:3], (2, 1, 1))
    assert kitti_text(three_by_four) == kitti_text(np.tile(np.eye(4), (2, 1, 1))) == "1 0 0 0 0 1 0 0 0 0 1 0\n" * 2
    with pytest.raises(ValueError, match="^TUM timestamps must increase strictly$"):
        tum_text(np.array([0.0, 0.0]), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ValueError, match="^3 timestamps for 2 poses$"):
        tum_text(np.arange(3.0), np.tile(np.eye(4), (2, 1, 1)))
    column = tum_text(np.array([[0.5], [1.5]]), np.tile(np.eye(4), (2, 1, 1)))  # (N, 1) timestamps
    assert column == "0.5 0 0 0 0 0 0 1\n1.5 0 0 0 0 0 0 1\n"
    assert run_name("--ORB--", "spread:1", 2) == "ORB_spread-1_seed2"
    assert run_name("", "--", 0) == "x_x_seed0"


@pytest.mark.parametrize("stamps,written", [
    ([0.5, 0.7], [0.5, 0.7]),            # two increasing stamps are kept
    ([1.0, 2.0, 2.5], [1.0, 2.0, 2.5]),  # steps below 1 s are fine
    ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0]),  # a repeated stamp: frame indices instead
    ([3.0, 2.0, 1.0], [0.0, 1.0, 2.0]),
    ([7.0], [0.0]),                      # a single stamp: the index
])
def test_save_run_timestamps(tmp_path, stamps, written):
    n = len(written)
    gt = np.tile(np.eye(4), (n, 1, 1))
    paths = save_run(tmp_path, "KITTI 00/left", np.array(stamps), gt, gt, "A_b_seed0")
    assert paths["tum"] == tmp_path / "KITTI-00-left" / "A_b_seed0.tum"
    for name in ("gt.tum", "A_b_seed0.tum"):
        rows = (tmp_path / "KITTI-00-left" / name).read_text().splitlines()
        assert [float(r.split()[0]) for r in rows] == written
