"""Every drop-in example runs on the bundled sample and prints sane numbers, bare and wrapped."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def examples():
    sys.path.insert(0, str(EXAMPLES))
    try:
        yield lambda name: importlib.import_module(name)
    finally:
        sys.path.remove(str(EXAMPLES))


def test_klt_vo_example(examples, capsys):
    out = examples("klt_vo").main()
    assert set(out) == {"bare", "wrapped"}
    for r in out.values():
        assert 0 < r["ate_m"] < 1.5      # 30.5 m of trajectory
        assert r["detections"] >= 1
    assert out["wrapped"]["keypoints_per_detection"] < out["bare"]["keypoints_per_detection"]
    assert "wrapped ATE" in capsys.readouterr().out


def test_two_view_example(examples):
    out = examples("two_view").main(None, 5)
    for r in out.values():
        assert r["inliers"] > 30 and 0 < r["inlier_ratio"] <= 1
        assert r["rot_err_deg"] < 2.0
    assert out["wrapped"]["keypoints"] == out["bare"]["keypoints"]  # the count the client configured


def test_draw_keypoints_example(examples, tmp_path):
    target = tmp_path / "kp.png"
    res = examples("draw_keypoints").main(["--out", str(target)])
    assert res["kept"] + res["dropped"] == res["bare"] == res["returned"] == res["kept"] + res["added"]
    assert 0.2 * res["bare"] <= res["added"] == res["dropped"]  # ≥ 20 % replaced
    img = cv2.imread(str(target))
    assert img is not None and img.shape == (2 * 376, 1241, 3)


def test_vo_example(examples, capsys):
    examples("vo_kitti").main("sample")
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("ORB ") for line in lines)
    assert any(line.startswith("ORB+PIXER") for line in lines)


def _yaw(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _small_baseline_scene(seed, baseline, n=200, f=500.0):
    """Points 2–6 m away; camera 2 = yaw 0.5° and a sideways step of 1–3 cm: every point lies
    beyond recoverPose's hidden 50-baseline limit. Returns (points in camera 1, in camera 2,
    R with X_2 = R X_1 + t, K)."""
    rng = np.random.default_rng(seed)
    K = np.array([[f, 0, 320.0], [0, f, 240.0], [0, 0, 1.0]])
    X = np.c_[rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(2, 6, n)]
    R = _yaw(0.5)
    X2 = X @ R.T + np.array([baseline, 0.0, 0.0])
    p = X[:, :2] / X[:, 2:] * f + [320, 240]
    q = X2[:, :2] / X2[:, 2:] * f + [320, 240]
    return p + rng.normal(0, 0.3, p.shape), q + rng.normal(0, 0.3, q.shape), R, K


@pytest.mark.parametrize("name", ["klt_vo", "two_view"])
def test_examples_recover_pose_with_every_inlier_voting(examples, name):
    """Issue #47 item 7: the examples' recoverPose passes distanceThresh (1e9, as
    pixer_cv.eval.two_view does). With OpenCV's hidden 50-baseline limit no point voted in
    these scenes and 2, 4 and 2 of 20 came back rotated ~180° (1, 2, 3 cm); now every one is
    within 2° — and the example's rotation is pixer_cv's own decomposition of the same E."""
    from pixer_cv.eval.two_view import recover_pose

    mod = examples(name)
    assert mod.FAR == 1e9
    for baseline in (0.01, 0.02, 0.03):
        for seed in range(20):
            p, q, R_true, K = _small_baseline_scene(seed, baseline)
            R, t, inl = mod.relative_motion(p, q, K)  # current = camera 1, reference = camera 2
            cos = (np.trace(R.T @ R_true) - 1) / 2
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 2.0, (baseline, seed)
            E, inl2 = cv2.findEssentialMat(p, q, K, cv2.RANSAC, 0.999, 1.0)
            np.testing.assert_array_equal(inl, inl2)  # the RANSAC mask, untouched by recoverPose
            R_ref, t_ref, _ = recover_pose(E, p, q, K, inl2)
            np.testing.assert_array_equal(R, R_ref)
            np.testing.assert_array_equal(t.ravel(), t_ref)
