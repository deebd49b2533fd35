"""KLT-tracking front-end: a rendered sequence with known motion, re-detection, seeds, controls."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences import Sequence, load_sequence
from pixer_cv.eval import core, klt, vo
from pixer_cv.eval.metrics import trajectory_length
from pixer_cv.eval.replay import DetectionMemo

W, H = 640, 480
K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])


def _yaw(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _poses(n):
    """Forward 0.6 m/frame with a sideways wobble, a left then a right turn."""
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i in range(1, n):
        step = np.eye(4)
        step[:3, :3] = _yaw(3.0 if i < n // 2 else -3.0)
        step[:3, 3] = [0.15 * np.sin(i), 0.05 * np.cos(i), 0.6]
        poses[i] = poses[i - 1] @ step
    return poses


def _render(poses, n_points=2500, seed=0):
    """Images of bright Gaussian blobs at fixed random 3-D points, drawn at their exact
    (sub-pixel) projections: the only motion is the camera's."""
    rng = np.random.default_rng(seed)
    X = rng.uniform([-30, -12, 8], [30, 12, 60], size=(n_points, 3))
    level = rng.uniform(90, 255, n_points)
    images = []
    for T in poses:
        Tcw = np.linalg.inv(T)
        Xc = X @ Tcw[:3, :3].T + Tcw[:3, 3]
        img = np.full((H, W), 20, np.uint8)
        uv = Xc @ K.T
        uv = uv[:, :2] / uv[:, 2:3]
        ok = (Xc[:, 2] > 2.0) & (uv[:, 0] > 3) & (uv[:, 0] < W - 3) & (uv[:, 1] > 3) & (uv[:, 1] < H - 3)
        for (u, v), g in zip(uv[ok], level[ok]):
            cv2.circle(img, (int(round(u * 16)), int(round(v * 16))), 2 * 16, int(g), -1,
                       cv2.LINE_AA, shift=4)
        images.append(cv2.GaussianBlur(img, (0, 0), 1.0))
    return images


@pytest.fixture(scope="module")
def blobs(tmp_path_factory) -> Sequence:
    poses = _poses(16)
    folder = tmp_path_factory.mktemp("blobs")
    paths = []
    for i, img in enumerate(_render(poses)):
        paths.append(folder / f"{i:06d}.png")
        cv2.imwrite(str(paths[-1]), img)
    return Sequence("blobs", paths, K, poses, np.arange(len(poses), dtype=np.float64))


def _gftt():
    return cv2.GFTTDetector_create(maxCorners=3000, qualityLevel=0.01, minDistance=3, blockSize=5)


def test_klt_recovers_known_motion(blobs):
    res = klt.run_klt_vo(blobs, _gftt(), seed=0)
    length = trajectory_length(blobs.poses)
    assert res.updated[1:].all()
    assert res.ate_rmse_m < 0.015 * length, res.summary()
    assert res.rpe_rot_deg < 0.25    # of 3 deg yaw per frame
    assert res.extra["frontend"] == "klt" and res.extra["start_frame"] == 0
    assert (res.n_inliers[1:] <= res.n_matches[1:]).all()
    assert (res.n_matches[1:] > 100).all()


def test_inverted_composition_fails_for_klt(blobs, monkeypatch):
    right = klt.run_klt_vo(blobs, _gftt(), seed=0)

    def wrong(T_wc_ref, rel, scale):
        T = rel.T_ref_cur
        T[:3, 3] *= scale
        return np.asarray(T_wc_ref) @ np.linalg.inv(T)

    monkeypatch.setattr(core, "compose_pose", wrong)
    res = klt.run_klt_vo(blobs, _gftt(), seed=0)
    assert res.ate_rmse_m > 2 * right.ate_rmse_m


def test_redetects_below_min_tracks(blobs):
    every = klt.run_klt_vo(blobs, _gftt(), options=klt.KLTOptions(min_tracks=100_000))
    rarely = klt.run_klt_vo(blobs, _gftt(), options=klt.KLTOptions(min_tracks=10))
    assert every.extra["detections"] == len(blobs)   # each frame's tracks are replaced
    assert rarely.extra["detections"] == 1            # the first detection lasts the run
    assert rarely.n_keypoints[-1] < rarely.n_keypoints[1]  # tracks leave the view


def test_fb_check_only_removes_tracks(blobs):
    ref, cur = cv2.imread(str(blobs.image_paths[0]), 0), cv2.imread(str(blobs.image_paths[1]), 0)
    pts = cv2.KeyPoint_convert(_gftt().detect(ref))
    a_ref, a_cur = klt.track(ref, cur, pts)
    b_ref, b_cur = klt.track(ref, cur, pts, klt.KLTOptions(fb_check=True, fb_max_px=0.05))
    assert 0 < len(b_ref) < len(a_ref)
    both = {tuple(p) for p in a_ref.tolist()}
    assert all(tuple(p) in both for p in b_ref.tolist())


def test_seeds_move_the_start_frame_and_memo_is_exact(blobs):
    memo = DetectionMemo(_gftt())
    runs = [klt.run_klt_vo(blobs, memo, seed=s, options=klt.KLTOptions(start_step=2)) for s in range(3)]
    assert [r.extra["start_frame"] for r in runs] == [0, 2, 4]
    assert [r.frames for r in runs] == [16, 14, 12]
    again = klt.run_klt_vo(blobs, _gftt(), seed=1, options=klt.KLTOptions(start_step=2))
    np.testing.assert_array_equal(again.poses, runs[1].poses)   # memo replays exactly
    with pytest.raises(ValueError, match="starts at frame"):
        klt.run_klt_vo(blobs, _gftt(), seed=20)


def test_control_keeps_fraction_at_every_detection(blobs):
    opts = klt.KLTOptions(min_tracks=100_000)
    base = klt.run_klt_vo(blobs, _gftt(), options=opts)
    half = klt.run_klt_vo(blobs, _gftt(), options=opts, control=("response", 0.5))
    assert half.kp_mean == pytest.approx(0.5 * base.kp_mean, abs=1)
    assert (half.n_matches[1:] < base.n_matches[1:]).all()


def test_klt_on_real_sample_with_wrap(ramp_pixer):
    import pixer_cv

    seq = load_sequence("sample", max_frames=10)
    fast = cv2.FastFeatureDetector_create(25)
    bare = klt.run_klt_vo(seq, fast)
    wrapped = klt.run_klt_vo(seq, pixer_cv.wrap(cv2.FastFeatureDetector_create(25), model=ramp_pixer,
                                               policy="spread:keep=0.7,pool=1,veto=0.3"))
    assert wrapped.kp_mean == pytest.approx(0.7 * bare.kp_mean, rel=0.02)
    assert bare.ate_rmse_m < 0.05 * trajectory_length(seq.poses)
    assert wrapped.mask_area_pct == pytest.approx(100.0)   # a keypoint-level veto masks no area


def test_bad_options_are_refused():
    with pytest.raises(ValueError):
        klt.KLTOptions(win=1)
    with pytest.raises(ValueError):
        klt.KLTOptions(fb_max_px=0)
    with pytest.raises(TypeError, match="detect"):
        klt.run_klt_vo(load_sequence("sample", max_frames=3), object())
