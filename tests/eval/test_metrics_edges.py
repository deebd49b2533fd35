"""metrics by hand where mutmut found the suite silent (issue #41 item 5): shapes refused by
name, defaults, degenerate alignments, the nearest rotation of a reflection, RPE's edges."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pixer_cv.eval import metrics as m


def _poses(ts, Rs=None):
    out = np.tile(np.eye(4), (len(ts), 1, 1))
    out[:, :3, 3] = np.asarray(ts, np.float64)
    if Rs is not None:
        out[:, :3, :3] = Rs
    return out


def test_positions_refuse_other_shapes_by_name():
    for bad in (np.zeros((2, 3, 4)), np.zeros((3, 2)), np.zeros(3)):
        with pytest.raises(ValueError, match=r"^expected \(N, 4, 4\) poses or \(N, 3\) positions, got shape"):
            m.trajectory_length(bad)
    assert m.trajectory_length(np.array([[0.0, 0, 0], [3.0, 4.0, 0]])) == 5.0  # two points: one step
    assert m.trajectory_length(np.array([[1.0, 2.0, 3.0]])) == 0.0


def test_umeyama_defaults_shapes_and_degenerate_sets():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(6, 3)) * 0.1  # variance below 1: the scale must still be estimated
    R, t, s = m.umeyama_alignment(src, 2.0 * src)
    assert s == 1.0  # SE(3) by default
    R, t, s = m.umeyama_alignment(src, 2.0 * src, with_scale=True)
    assert s == pytest.approx(2.0, abs=1e-12) and np.allclose(R, np.eye(3), atol=1e-12)
    same = np.tile([[1.0, 2.0, 3.0]], (4, 1))  # no spread at all: scale 1, pure translation
    R, t, s = m.umeyama_alignment(same, same + [0.5, 0, 0], with_scale=True)
    assert s == 1.0 and np.allclose(t, [0.5, 0, 0])
    R, t, s = m.umeyama_alignment([[1.0, 2.0, 3.0]], [[2.0, 2.0, 2.0]])  # one point aligns
    assert np.allclose(R @ [1.0, 2.0, 3.0] + t, [2.0, 2.0, 2.0])
    for a, b in ((np.zeros((4, 2)), np.zeros((4, 2))), (np.zeros((4, 3)), np.zeros((5, 3))),
                 (np.zeros(3), np.zeros(3))):
        with pytest.raises(ValueError, match=r"^src and dst must both be \(N, 3\), got"):
            m.umeyama_alignment(a, b)
    with pytest.raises(ValueError, match="^cannot align empty point sets$"):
        m.umeyama_alignment(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"^est and gt differ in shape: \(2, 3\) vs \(3, 3\)$"):
        m.ate_rmse(np.zeros((2, 3)), np.zeros((3, 3)))
    aligned = m.align_trajectory(_poses(src), _poses(2.0 * src))  # SE(3) by default: no scale
    assert np.allclose(aligned[:, :3, 3] - aligned[:, :3, 3].mean(0), src - src.mean(0), atol=1e-12)


def test_nearest_rotation_flips_the_smallest_singular_direction():
    """diag(3, 2, −1) is a reflection: the nearest rotation flips the axis of the smallest
    singular value (the third), giving I — not diag(1, −1, −1)."""
    assert np.allclose(m.nearest_rotation(np.diag([3.0, 2.0, -1.0])), np.eye(3), atol=1e-12)
    batch = m.nearest_rotation(np.stack([np.diag([3.0, 2.0, -1.0]), np.diag([1.0, 1.0, 1.0])]))
    assert np.allclose(batch, np.stack([np.eye(3), np.eye(3)]), atol=1e-12)


def test_rpe_shapes_the_delta_boundary_and_nan_results():
    gt = _poses([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    for a, b in ((gt[:, :3], gt[:, :3]), (gt, gt[:2]), (gt[0], gt[0])):
        with pytest.raises(ValueError, match=r"^est and gt must both be \(N, 4, 4\), got"):
            m.rpe(a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mean of an empty slice: len == delta is handled
        r = m.rpe(gt, gt, delta=3)
    assert (r.n_pairs, r.n_dir_pairs) == (0, 0) and math.isnan(r.rot_deg) and math.isnan(r.trans_dir_deg)
    r = m.rpe(gt, gt, delta=2)
    assert (r.rot_deg, r.trans_dir_deg, r.n_pairs, r.n_dir_pairs) == (0.0, 0.0, 1, 1)


def test_rpe_min_motion_default_and_the_estimate_floor():
    """GT steps 2, 2, 2, 0.1: the default floor is 0.1 × median = 0.2, so the 0.1 step has no
    direction (3 pairs). An estimated step of exactly 1e-12 counts as no motion."""
    gt = _poses(np.cumsum([[0, 0, 0], [2, 0, 0], [2, 0, 0], [2, 0, 0], [0.1, 0, 0]], axis=0))
    assert m.rpe(gt, gt).n_dir_pairs == 3
    assert m.rpe(gt, gt, min_motion=0.05).n_dir_pairs == 4
    est = _poses([[0, 0, 0], [1e-12, 0, 0], [1e-12 + 1.0, 0, 0]])
    ref = _poses([[0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    assert m.rpe(est, ref).n_dir_pairs == 1


def test_rpe_opposite_directions_are_exactly_180_degrees():
    rng = np.random.default_rng(5)
    steps = rng.normal(size=(200, 3))
    gt = _poses(np.cumsum(np.r_[np.zeros((1, 3)), steps], axis=0))
    est = _poses(np.cumsum(np.r_[np.zeros((1, 3)), -3.0 * steps], axis=0))
    r = m.rpe(est, gt, min_motion=0.0)
    assert r.n_dir_pairs == 200 and abs(r.trans_dir_deg - 180.0) < 1e-6
