"""The one essential-matrix decomposition (issue #41 item 2): every inlier votes, so small
baselines do not return a 180°-flipped rotation; VO core and label makers share it."""
from __future__ import annotations

import ast
from pathlib import Path

import cv2
import numpy as np
import pytest

from pixer_cv.data.ransac_labels import RansacLabelConfig, fit_geometry
from pixer_cv.eval.core import estimate_relative_pose
from pixer_cv.eval.two_view import DISTANCE_THRESH, recover_pose

F = 500.0
K = np.array([[F, 0, 320.0], [0, F, 240.0], [0, 0, 1.0]])


def _yaw(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _scene(seed: int, baseline: float, noise: float = 0.3, n: int = 200):
    """Points at 2–6 m, camera 2 = yaw 0.5° and a sideways step of ``baseline`` metres."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(2, 6, n)]
    R = _yaw(0.5)
    X2 = X @ R.T + np.array([baseline, 0.0, 0.0])
    p = X[:, :2] / X[:, 2:] * F + [320, 240]
    q = X2[:, :2] / X2[:, 2:] * F + [320, 240]
    return p + rng.normal(0, noise, p.shape), q + rng.normal(0, noise, q.shape), R


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))))


@pytest.mark.parametrize("baseline", [0.01, 0.02, 0.03])
def test_small_baseline_labels_never_flip_the_rotation(baseline):
    """Before the shared helper, fit_geometry used OpenCV's hidden 50-baseline depth limit:
    5/20, 8/20, 13/20 of these scenes came back rotated ~180°."""
    cfg = RansacLabelConfig(parallax=True)
    errors = []
    for seed in range(20):
        p, q, R = _scene(seed, baseline)
        fit = fit_geometry(p, q, K, cfg, seed)
        assert fit is not None and fit[1] is not None
        errors.append(_angle(fit[1], R))
    assert max(errors) < 2.0, errors


def test_recover_pose_noise_free_is_exact_and_leaves_the_mask():
    p, q, R = _scene(3, 0.2, noise=0.0, n=60)
    E, mask = cv2.findEssentialMat(p, q, K, cv2.RANSAC, 0.999, 0.5)
    before = mask.copy()
    R_est, t, good = recover_pose(E[:3], p, q, K, mask)
    np.testing.assert_array_equal(mask, before)
    assert _angle(R_est, R) < 1e-3
    np.testing.assert_allclose(t, [1.0, 0.0, 0.0], atol=1e-4)
    assert good == int((mask > 0).sum())
    assert DISTANCE_THRESH == 1e9


def test_recover_pose_refuses_bad_shapes():
    p, q, _ = _scene(0, 0.2, noise=0.0, n=10)
    with pytest.raises(ValueError, match="3×3"):
        recover_pose(np.eye(2), p, q, K)
    with pytest.raises(ValueError, match="differ"):
        recover_pose(np.eye(3), p, q[:5], K)
    with pytest.raises(ValueError, match="mask has 3 entries for 10 points"):
        recover_pose(np.eye(3), p, q, K, np.ones(3, np.uint8))


def test_the_vo_core_agrees_with_the_label_maker_on_small_baselines():
    """Both go through recover_pose: the VO core's T_ref_cur rotation is the inverse of the
    label maker's X_q = R X_p rotation for the same pair."""
    p, q, R = _scene(5, 0.01)
    rel = estimate_relative_pose(q, p, K, seed=None)  # ref = camera 2, cur = camera 1
    assert rel is not None
    assert _angle(rel.R, R) < 2.0  # X_ref = R X_cur, i.e. camera 2 from camera 1


def test_only_one_recover_pose_call_in_the_package():
    root = Path(__file__).resolve().parents[2] / "pixer_cv"
    calls = []
    for f in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr == "recoverPose":
                calls.append(str(f.relative_to(root)))
    assert calls == ["eval/two_view.py"]


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


@pytest.mark.parametrize("shape", ["flat", "column"])
def test_recover_pose_leaves_the_mask_when_inliers_fail_cheirality(shape):
    """Issue #47 item 1: 40 points in front of both cameras and 10 behind both (z < 0, they
    satisfy the epipolar constraint exactly but fail cheirality). OpenCV zeroes the mask
    entries of the 10 behind; the caller's array must still read all ones, bit for bit."""
    rng = np.random.default_rng(7)
    R = _yaw(2.0)
    t = np.array([0.3, 0.0, 0.0])
    front = np.c_[rng.uniform(-2, 2, 40), rng.uniform(-1.5, 1.5, 40), rng.uniform(3, 6, 40)]
    behind = np.c_[rng.uniform(-2, 2, 10), rng.uniform(-1.5, 1.5, 10), rng.uniform(-6, -3, 10)]
    X = np.r_[front, behind]
    X2 = X @ R.T + t
    p = X[:, :2] / X[:, 2:] * F + [320, 240]
    q = X2[:, :2] / X2[:, 2:] * F + [320, 240]
    E = _skew(t / np.linalg.norm(t)) @ R
    mask = np.ones(50, np.uint8) if shape == "flat" else np.ones((50, 1), np.uint8)
    before = mask.copy()
    R_est, t_est, good = recover_pose(E, p, q, K, mask)
    assert good == 40  # the 10 behind failed cheirality: OpenCV wrote zeros into its mask
    np.testing.assert_array_equal(mask, before)
    assert mask.shape == before.shape and mask.dtype == np.uint8
    assert mask.tobytes() == before.tobytes()
    assert _angle(R_est, R) < 1e-6
    np.testing.assert_allclose(t_est, [1.0, 0.0, 0.0], atol=1e-9)
