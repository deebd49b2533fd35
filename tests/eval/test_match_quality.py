from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences import load_sequence
from pixer_cv.eval import match_quality as mq
from pixer_cv.policies import Fixed, Spread, parse_policy

K = np.array([[718.856, 0.0, 607.19], [0.0, 718.856, 185.22], [0.0, 0.0, 1.0]])


def _pose(yaw_deg, t):
    a = np.radians(yaw_deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    T[:3, 3] = t
    return T


def _project(T_wc, X):
    Tcw = np.linalg.inv(T_wc)
    Xc = X @ Tcw[:3, :3].T + Tcw[:3, 3]
    uv = Xc @ K.T
    return uv[:, :2] / uv[:, 2:3]


def test_gt_fundamental_true_matches_have_zero_sampson_distance():
    rng = np.random.default_rng(0)
    X = rng.uniform([-10, -3, 5], [10, 3, 40], size=(200, 3))
    T_ref, T_cur = _pose(0.0, [0, 0, 0]), _pose(4.0, [0.3, 0.05, 1.0])
    p_ref, p_cur = _project(T_ref, X), _project(T_cur, X)
    F = mq.gt_fundamental(T_ref, T_cur, K)
    d = mq.sampson_px(F, p_ref, p_cur)
    assert d.max() < 1e-6
    # swapping the roles of the frames (the wrong convention) is not consistent
    assert mq.sampson_px(mq.gt_fundamental(T_cur, T_ref, K), p_ref, p_cur).max() > 1.0
    # a match moved 5 px off its epipolar line in one image: Sampson shares that error between
    # the two images (first-order), so it lies between 5/sqrt(2)-ish and 5 px
    line = F @ np.r_[p_cur[0], 1.0]
    normal = line[:2] / np.linalg.norm(line[:2])
    off = mq.sampson_px(F, (p_ref[0] + 5 * normal)[None], p_cur[:1])
    assert 2.5 < off[0] <= 5.0 + 1e-9
    with pytest.raises(ValueError, match="same camera centre"):
        mq.gt_fundamental(T_ref, T_ref, K)


def test_pairs_by_baseline():
    centres = np.c_[np.cumsum(np.full(20, 0.1)), np.zeros(20), np.zeros(20)]
    pairs = mq.pairs_by_baseline(centres, 0.25, stride=2)
    assert pairs[0] == (0, 3) and all(j - i == 3 for i, j in pairs)
    assert [i for i, _ in pairs] == list(range(0, 17, 2))
    assert mq.pairs_by_baseline(centres, 5.0, max_gap=10) == []
    with pytest.raises(ValueError):
        mq.pairs_by_baseline(centres, 0.0)


def test_within_frame_quantile():
    q = mq.within_frame_quantile(np.array([3.0, 1.0, 2.0]))
    assert q.tolist() == [1.0, 0.0, 0.5]
    assert mq.within_frame_quantile(np.array([7.0])).tolist() == [0.0]


def test_select_all_equal_counts(ramp_pixer, kitti_frame):
    det = cv2.ORB_create(2000)
    kps = det.detect(kitti_frame, None)
    pts = np.array([k.pt for k in kps])
    feat = ramp_pixer.featureness(kitti_frame)
    prob, unc, _ = feat.at(pts)
    frame = mq.ScoredFrame(pts, np.array([k.response for k in kps], np.float32), None, prob, unc)
    rng = np.random.default_rng(0)
    sel = mq.select_all(frame, Spread(n=500, pool=1), 0.7, rng, kitti_frame.shape)
    assert set(sel) == set(mq.SELECTIONS)
    assert len(sel["all"]) == len(pts)
    for name in mq.SELECTIONS[1:]:
        assert len(sel[name]) == 500, name
        assert len(np.unique(sel[name])) == 500
    # budget larger than the detections: the keep fraction sets the count
    sel = mq.select_all(frame, Spread(n=5000, pool=1), 0.7, rng, kitti_frame.shape)
    assert all(len(sel[n]) == round(0.7 * len(pts)) for n in mq.SELECTIONS[1:])
    # the ramp P grows to the right: the score-top selection sits right of the response one
    sel = mq.select_all(frame, Spread(n=500, pool=1), 0.7, rng, kitti_frame.shape)
    assert pts[sel["score-top"], 0].mean() > pts[sel["response"], 0].mean() + 100


def test_evaluate_selections_on_real_frames(ramp_pixer):
    seq = load_sequence("sample", max_frames=6)
    pairs = mq.pairs_by_baseline(seq.centres, 0.5)
    res = mq.evaluate_selections(seq, cv2.ORB_create(1500), ramp_pixer, parse_policy("spread:700,pool=1"),
                                 pairs, threshold_px=1.0)
    allr = res["all"]
    assert allr["pairs"] == len(pairs) == 5
    # KITTI frames with the true geometry: most ratio-test matches are correct
    assert allr["precision"] > 0.6 and allr["correct_per_pair"] > 300
    for name in mq.SELECTIONS[1:]:
        assert res[name]["kp_per_frame"] == pytest.approx(700, abs=1)
        assert res[name]["correct_per_pair"] < allr["correct_per_pair"]
    # spreading over a grid covers more cells than the response top-k at the same count
    assert res["spread"]["cells_per_pair"] > res["response"]["cells_per_pair"]
    for name in ("ssc", "quadtree"):  # issue #40: the two spread controls, measured here too
        assert res[name]["cells_per_pair"] > res["response"]["cells_per_pair"], name
    assert set(res["by_rank"]) == set(mq.RANKED_QUANTITIES)
    assert all(len(v) == 5 and all(0.0 <= x <= 1.0 for x in v) for v in res["by_rank"].values())
    with pytest.raises(ValueError, match="keypoint-level"):
        mq.evaluate_selections(seq, cv2.ORB_create(), ramp_pixer, Fixed(), pairs)
    with pytest.raises(ValueError, match="keep"):
        mq.evaluate_selections(seq, cv2.ORB_create(), ramp_pixer, Spread(n=10, pool=1), pairs, keep=0.0)


class _CountingSequence:
    """Frames 0 … n−1 of a fake posed sequence: ``image(i)`` records the read, the camera moves
    1 m along x per frame (every pair has a baseline)."""

    name = "counting"

    def __init__(self, n):
        self.reads = []
        self.K = K
        self.poses = [_pose(0.0, [float(i), 0.0, 0.0]) for i in range(n)]

    def __len__(self):
        return len(self.poses)

    def image(self, i):
        self.reads.append(int(i))
        return np.zeros((48, 64), np.uint8)


class _NoPixer:
    def featureness(self, image):
        return None


def _empty_frame(*args, **kwargs):
    z = np.zeros(0, np.float32)
    return mq.ScoredFrame(np.zeros((0, 2)), z, None, z, z)


@pytest.mark.parametrize("pairs", [
    # step 1 at stride 2, then the same step at offset 1: the old LRU (2·gap + 2 = 4 frames)
    # had evicted 1, 3, 5, 7 before their second pair — 18 computations for 10 frames
    [(i, i + 1) for i in range(0, 9, 2)] + [(i, i + 1) for i in range(1, 8, 2)],
    # step 3 at stride 3, then step 1 over the same frames: 11 computations for 10 before (LRU of 8)
    [(i, i + 3) for i in range(0, 7, 3)] + [(i, i + 1) for i in range(9)],
    # backward pairs (reference after current): the old size 2·(−2) + 2 < 0 emptied the
    # cache and then raised KeyError popping an empty one
    [(i + 2, i) for i in range(6)],
    # pairs_by_baseline's own shape (stride 2): once each before as after
    [(i, i + 2) for i in range(0, 8, 2)],
])
def test_each_frame_is_computed_once_whatever_the_steps_and_strides(monkeypatch, pairs):
    """Issue #47 item 6: the frames are those of pose_quality's cache — computed at their first
    read, kept until their last pair — so each frame is read and detected exactly once."""
    monkeypatch.setattr(mq, "detect_scored", _empty_frame)
    monkeypatch.setattr(mq, "select_all", lambda f, *a, **k: {n: np.zeros(0, np.int64) for n in mq.SELECTIONS})
    seq = _CountingSequence(12)
    res = mq.evaluate_selections(seq, cv2.ORB_create(), _NoPixer(), Spread(n=10, pool=1), pairs)
    frames = sorted({f for p in pairs for f in p})
    assert sorted(seq.reads) == frames  # each frame read (so detected, scored, selected) once
    assert res["all"]["pairs"] == len(pairs)


def test_the_two_evaluations_share_one_frame_cache():
    from pixer_cv.eval import frame_cache, pose_quality

    assert pose_quality._Frames is frame_cache.FrameCache
    assert mq.FrameCache is frame_cache.FrameCache
