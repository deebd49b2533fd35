from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences import Sequence, load_sequence
from pixer_cv.eval import controls, core, vo
from pixer_cv.eval.metrics import trajectory_length

K = np.array([[718.856, 0.0, 607.19], [0.0, 718.856, 185.22], [0.0, 0.0, 1.0]])
W, H = 1241, 376


def _yaw(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _pitch(deg):
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _camera_path(n=30):
    """Camera-to-world poses: forward ~1 m/frame, left then right turns, pitching up and down."""
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i in range(1, n):
        step = np.eye(4)
        step[:3, :3] = _yaw(4.0 if i < n // 2 else -5.0) @ _pitch(3.0 * np.sin(i / 3.0))
        step[:3, 3] = [0.2 * np.sin(i), 0.3 * np.cos(i / 2.0), 1.0]
        poses[i] = poses[i - 1] @ step
    return poses


def _project_tracks(poses, n_points=3000, seed=0):
    rng = np.random.default_rng(seed)
    centres = poses[:, :3, 3]
    lo, hi = centres.min(0) - [25, 12, 5], centres.max(0) + [25, 12, 40]
    X = rng.uniform(lo, hi, size=(n_points, 3))
    tracks = np.full((len(poses), n_points, 2), np.nan)
    for i, T in enumerate(poses):
        Tcw = np.linalg.inv(T)
        Xc = X @ Tcw[:3, :3].T + Tcw[:3, 3]
        front = Xc[:, 2] > 1.0
        uv = Xc @ K.T
        uv = uv[:, :2] / uv[:, 2:3]
        ok = front & (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
        tracks[i, ok] = uv[ok]
    return tracks


def run_on_tracks(tracks, K, gt_poses, *, seed=0, name="tracks"):
    """The pose core on given point tracks (N, M, 2; NaN unseen) instead of images: the
    correspondences of the reference frame and frame k are the tracks visible in both."""
    tracks = np.asarray(tracks, dtype=np.float64)
    gt_poses = np.asarray(gt_poses, dtype=np.float64)
    tr = core.Tracker(K, gt_poses, seed, core.VOConfig())
    visible = np.isfinite(tracks).all(axis=2)
    log = core.FrameLog()
    log.add(int(visible[0].sum()), 0, 0, 0.0, True)
    for k in range(1, len(tracks)):
        both = visible[k] & visible[tr.ref]
        inl, ok = tr.step(k, tracks[tr.ref][both], tracks[k][both])
        if ok:
            tr.set_reference(k)
        log.add(int(visible[k].sum()), int(both.sum()), inl, 0.0, ok)
    return log.result(tr, name, "tracks", seed, None)


def test_estimate_relative_pose_convention():
    """recoverPose(E, cur, ref) gives the current camera's pose in the reference frame."""
    T_w_ref = np.eye(4)
    T_w_cur = np.eye(4)
    T_w_cur[:3, :3] = _yaw(5.0)
    T_w_cur[:3, 3] = [0.3, 0.0, 1.0]
    tracks = _project_tracks(np.stack([T_w_ref, T_w_cur]), n_points=400)
    both = np.isfinite(tracks).all(axis=(0, 2))
    rel = core.estimate_relative_pose(tracks[0, both], tracks[1, both], K, seed=0)
    assert rel is not None and rel.n_inliers > 0.9 * both.sum()
    T_ref_cur = np.linalg.inv(T_w_ref) @ T_w_cur
    np.testing.assert_allclose(rel.R, T_ref_cur[:3, :3], atol=1e-6)
    np.testing.assert_allclose(rel.t, T_ref_cur[:3, 3] / np.linalg.norm(T_ref_cur[:3, 3]), atol=1e-6)
    assert core.estimate_relative_pose(tracks[0, both][:4], tracks[1, both][:4], K) is None


def test_run_vo_on_tracks_recovers_trajectory():
    gt = _camera_path()
    res = run_on_tracks(_project_tracks(gt), K, gt, seed=0)
    length = trajectory_length(gt)
    assert res.updated[1:].all()
    assert res.ate_rmse_m < 0.01 * length
    assert res.rpe_rot_deg < 0.01
    np.testing.assert_allclose(res.poses[:, :3, 3], gt[:, :3, 3], atol=0.1)


def test_inverted_composition_fails(monkeypatch):
    """Composing with inv([R|t]) (the wrong reading of recoverPose) is caught by the check."""
    gt = _camera_path()

    def wrong(T_wc_ref, rel, scale):
        T = rel.T_ref_cur
        T[:3, 3] *= scale
        return T_wc_ref @ np.linalg.inv(T)

    monkeypatch.setattr(core, "compose_pose", wrong)
    res = run_on_tracks(_project_tracks(gt), K, gt, seed=0)
    assert res.ate_rmse_m > 0.01 * trajectory_length(gt)


def test_skip_rule_keeps_reference():
    gt = _camera_path(8)
    gt[3:] = gt[3:].copy()
    gt[3] = gt[2]  # no motion between frames 2 and 3: median shift 0 -> skipped
    tracks = _project_tracks(gt)
    res = run_on_tracks(tracks, K, gt)
    assert not res.updated[3] and res.updated[4]
    np.testing.assert_allclose(res.poses[3], res.poses[2])
    assert res.ate_rmse_m < 1e-3
    # too few points: every frame is skipped, poses stay at the first one
    few = tracks.copy()
    few[:, 4:] = np.nan
    res = run_on_tracks(few, K, gt)
    assert not res.updated[1:].any()
    np.testing.assert_allclose(res.poses, np.repeat(gt[:1], len(gt), axis=0))


def test_seed_changes_ransac_but_is_deterministic():
    gt = _camera_path(6)
    tracks = _project_tracks(gt)
    rng = np.random.default_rng(3)
    noisy = tracks + rng.normal(0, 0.7, tracks.shape)
    a = run_on_tracks(noisy, K, gt, seed=1)
    b = run_on_tracks(noisy, K, gt, seed=1)
    c = run_on_tracks(noisy, K, gt, seed=2)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.array_equal(a.poses, c.poses)


class _FakeFeat:
    def __init__(self, mask):
        self.mask = mask


class _MaskedORB:
    """ORB exposing a fake ``last_featureness`` (keeps the left half)."""

    def __init__(self):
        self.orb = cv2.ORB_create(500)
        self.last_featureness = None

    def detectAndCompute(self, image, mask):
        keep = np.zeros(image.shape, np.uint8)
        keep[:, : image.shape[1] // 2] = 255
        self.last_featureness = _FakeFeat(keep)
        return self.orb.detectAndCompute(image, keep)

    def defaultNorm(self):
        return self.orb.defaultNorm()


@pytest.fixture(scope="module")
def sample15() -> Sequence:
    return load_sequence("sample", max_frames=15)


def test_run_vo_real_sample_orb(sample15):
    res = vo.run_vo(sample15, cv2.ORB_create(2000), seed=0)
    length = trajectory_length(sample15.poses)
    assert res.frames == 15 and res.poses.shape == (15, 4, 4)
    assert length > 10
    assert res.ate_rmse_m < 0.05 * length, res.summary()
    assert res.rpe_rot_deg < 1.0
    assert res.kp_mean > 1500
    assert res.updated[1:].mean() > 0.9
    assert res.frame_ms_median > 0 and res.mask_area_pct is None
    assert (res.n_inliers[1:] <= res.n_matches[1:]).all()


def test_run_vo_controls_and_mask(sample15):
    seq = sample15.head(5)
    base = vo.run_vo(seq, cv2.ORB_create(1000))
    rnd = vo.run_vo(seq, cv2.ORB_create(1000), control=("random", 0.5), seed=0)
    rsp = vo.run_vo(seq, cv2.ORB_create(1000), control=("response", 0.5))
    assert rnd.kp_mean == pytest.approx(base.kp_mean * 0.5, abs=1)
    assert rsp.kp_mean == pytest.approx(base.kp_mean * 0.5, abs=1)
    masked = vo.run_vo(seq, _MaskedORB())
    assert masked.mask_area_pct == pytest.approx(50.0, abs=0.5)
    # keep-mask callback on correspondences: drop every match -> all frames skipped
    none = vo.run_vo(seq, cv2.ORB_create(500), keep_mask_fn=lambda k, img: np.zeros_like(img))
    assert (none.n_matches[1:] == 0).all() and not none.updated[1:].any()


def test_apply_control_keeps_descriptors_aligned():
    kps = [cv2.KeyPoint(float(i), 0.0, 3.0, response=float(i)) for i in range(10)]
    des = np.arange(10, dtype=np.uint8).reshape(10, 1)
    k2, d2 = controls.apply_control(kps, des, ("response", 0.3), np.random.default_rng(0))
    assert [k.pt[0] for k in k2] == [7.0, 8.0, 9.0]
    np.testing.assert_array_equal(d2.ravel(), [7, 8, 9])
    k3, d3 = controls.apply_control(kps, des, ("random", 0.5), np.random.default_rng(0))
    assert len(k3) == 5 and [int(k.pt[0]) for k in k3] == d3.ravel().tolist()
    assert controls.parse_control("random:0.25") == ("random", 0.25)
    for bad in ("random", "foo:0.5", "random:0", "response:1.5", "random:x"):
        with pytest.raises(ValueError):
            controls.parse_control(bad)


def test_small_baseline_has_no_decomposition_flips():
    """4 mm baselines at 0.5 m (hand-held desk case): no 180-degree rotation flips.

    With recoverPose's default cheirality depth limit (50 baselines) every point is ignored
    here and OpenCV returns an arbitrary decomposition (about 1 in 5 flipped in this setup).
    """
    from pixer_cv.eval.metrics import rotation_angle_deg

    Kd = np.array([[420.5, 0, 355.2], [0, 420.6, 250.3], [0, 0, 1.0]])
    rng = np.random.default_rng(0)
    for _ in range(20):
        X = np.c_[rng.uniform(-0.3, 0.3, (300, 2)), rng.uniform(0.4, 0.55, 300)]
        R = _yaw(rng.uniform(-1, 1))
        c = rng.normal(size=3)
        c = 0.004 * c / np.linalg.norm(c)  # current centre in the reference frame
        Xc = (X - c) @ R  # X_cur = R^T (X_ref - c), i.e. T_ref_cur = [R | c]
        p_ref = X @ Kd.T
        p_ref = p_ref[:, :2] / p_ref[:, 2:]
        p_cur = Xc @ Kd.T
        p_cur = p_cur[:, :2] / p_cur[:, 2:] + rng.normal(0, 0.3, (300, 2))
        rel = core.estimate_relative_pose(p_ref, p_cur, Kd, seed=1)
        assert rel is not None
        assert rotation_angle_deg(rel.R.T @ R) < 10


@pytest.mark.parametrize("estimator", ["usac", "prosac"])
def test_usac_estimators_recover_trajectory(estimator):
    gt = _camera_path(12)
    res = run_on_tracks(_project_tracks(gt), K, gt, seed=0)
    tr = core.Tracker(K, gt, 1, core.VOConfig(estimator=estimator))
    tracks = _project_tracks(gt)
    for k in range(1, len(gt)):
        both = np.isfinite(tracks[k]).all(1) & np.isfinite(tracks[tr.ref]).all(1)
        if tr.step(k, tracks[tr.ref][both], tracks[k][both])[1]:
            tr.set_reference(k)
    np.testing.assert_allclose(tr.poses[:, :3, 3], gt[:, :3, 3], atol=0.05)
    np.testing.assert_allclose(tr.poses[:, :3, 3], res.poses[:, :3, 3], atol=0.05)
    with pytest.raises(ValueError, match="unknown estimator"):
        core.estimate_relative_pose(tracks[0, :10], tracks[1, :10], K, estimator="lmeds")


def test_seed_zero_is_the_plain_opencv_run(monkeypatch):
    """Seed 0 hands the correspondences to cv2 in matcher order (no shuffle)."""
    seen = []
    orig = core.estimate_relative_pose

    def spy(*args, **kwargs):
        seen.append(kwargs.get("seed"))
        return orig(*args, **kwargs)

    monkeypatch.setattr(core, "estimate_relative_pose", spy)
    gt = _camera_path(4)
    run_on_tracks(_project_tracks(gt), K, gt, seed=0)
    run_on_tracks(_project_tracks(gt), K, gt, seed=2)
    assert seen[:3] == [None] * 3 and all(isinstance(s, int) for s in seen[3:])


def test_orders_and_prosac_on_real_frames(sample15, ramp_pixer, monkeypatch):
    import pixer_cv
    from pixer_cv import policies

    seq = sample15.head(6)
    with pytest.raises(ValueError, match="needs a pixer_cv.wrap"):
        vo.run_vo(seq, cv2.ORB_create(500), order="featureness")
    with pytest.raises(ValueError, match="unknown order"):
        vo.run_vo(seq, cv2.ORB_create(500), order="best")
    det = pixer_cv.wrap(cv2.ORB_create(1000), model=ramp_pixer, policy=policies.Spread(keep=0.7, pool=1, veto=0.3))
    length = trajectory_length(seq.poses)
    seen = []
    real = core.estimate_relative_pose
    monkeypatch.setattr(core, "estimate_relative_pose",
                        lambda ref, cur, *a, **k: seen.append((ref, cur)) or real(ref, cur, *a, **k))
    for order in ("featureness", "distance"):
        seen.clear()
        res = vo.run_vo(seq, det, estimator="prosac", order=order)
        assert res.updated[1:].all() and res.ate_rmse_m < 0.05 * length, (order, res.summary())
        assert res.kp_mean == pytest.approx(700, abs=2)
        if order == "featureness":  # ramp model: S = x/(W−1)·(1 − y/(H−1)), best first
            w, h = 1241 - 1, 376 - 1
            for ref, cur in seen:
                s = np.minimum(ref[:, 0] / w * (1 - ref[:, 1] / h), cur[:, 0] / w * (1 - cur[:, 1] / h))
                assert (np.diff(s) <= 0.02).all() and s[0] > s[-1]


@pytest.mark.parametrize("order", ["none", "distance"])
def test_match_cache_is_exact(sample15, order):
    """Seeds sharing a match cache give the same poses as without it; the cached matching time
    is still charged to the frame."""
    cache: dict = {}
    first = vo.run_vo(sample15, cv2.ORB_create(1500), seed=0, order=order, match_cache=cache)
    assert len(cache) == len(sample15) - 1  # one (reference, frame) pair per frame
    assert all(ms > 0 for _, _, ms in cache.values())
    np.testing.assert_array_equal(first.poses, vo.run_vo(sample15, cv2.ORB_create(1500), order=order).poses)
    for seed in (0, 1):
        cached = vo.run_vo(sample15, cv2.ORB_create(1500), seed=seed, order=order, match_cache=cache)
        plain = vo.run_vo(sample15, cv2.ORB_create(1500), seed=seed, order=order)
        np.testing.assert_array_equal(cached.poses, plain.poses)
        np.testing.assert_array_equal(cached.n_matches, plain.n_matches)
        np.testing.assert_array_equal(cached.n_inliers, plain.n_inliers)
        matching_ms = sum(ms for (ref, k), (_, _, ms) in cache.items() if ref == k - 1)
        assert cached.frame_ms[1:].sum() >= 0.5 * matching_ms  # replayed matching is charged


def test_scale_after_a_skipped_frame_comes_from_the_reference():
    """Bug: the scale of frame k taken from frame k−1 instead of the reference frame (the
    skipped frame here moves, so the two differ)."""
    gt = _camera_path(8)
    tracks = _project_tracks(gt)
    tracks[3] = np.nan                             # frame 3 sees nothing: skipped, but it moved
    res = run_on_tracks(tracks, K, gt, seed=0)
    assert not res.updated[3] and res.updated[4]
    step = np.linalg.norm(gt[4, :3, 3] - gt[2, :3, 3])
    assert np.linalg.norm(res.poses[4, :3, 3] - res.poses[2, :3, 3]) == pytest.approx(step, rel=1e-6)
    np.testing.assert_allclose(res.poses[4, :3, 3], gt[4, :3, 3], atol=0.02)
