"""pose_quality's bookkeeping by hand (issue #41 item 4): which frame seeds RANSAC, which column
each summary reads, what a record holds per pair."""
from __future__ import annotations

import cv2
import numpy as np

import pixer_cv.eval.pose_quality as pq
from pixer_cv.eval.pose_quality import Choice, PairResult, PoseQualityConfig, evaluate_pose_quality, summary_of
from pixer_cv.policies import parse_policy

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


class _Seq:
    name = "fake"
    K = K

    def __init__(self, n):
        self.n = n
        self.poses = [np.r_[np.c_[np.eye(3), [0.0, 0.0, float(i)]], [[0, 0, 0, 1.0]]] for i in range(n)]

    def __len__(self):
        return self.n

    def image(self, i):
        return i


def _fake_selections(det, image, choices, rng, prior=None, cell=32, over=None, **kw):
    pts = np.full((3, 2), float(image))
    des = np.zeros((3, 32), np.uint8)
    return {n: (pts, des) for n in ("bare", "pixer", "spread")}


def test_each_pair_is_seeded_by_its_second_frame_and_recorded_in_order(monkeypatch):
    """Pairs (0, 2), (1, 3) at step 2: pair_pose gets frame j (the VO seeds frame_seed(s, j),
    the current frame); the record keeps per pair its errors, keypoints and matches."""
    seen = []

    def fake_pair_pose(p_ref, p_cur, K_, R_gt, t_gt, frame, config):
        seen.append((int(p_ref[0, 0]), int(p_cur[0, 0]), frame))
        e = np.array([float(frame), 10.0 * frame])
        return PairResult(e, e / 2, e / 4, np.array([frame, frame]), np.array([1, 2]), 7 + frame)

    monkeypatch.setattr(pq, "frame_selections", _fake_selections)
    monkeypatch.setattr(pq, "match_points", lambda ref, cur, norm, cfg: (ref[0], cur[0]))
    monkeypatch.setattr(pq, "pair_pose", fake_pair_pose)
    cfg = PoseQualityConfig(step=2, seeds=2)
    res = evaluate_pose_quality(_Seq(4), cv2.ORB_create(10), [Choice("pixer", parse_policy("spread:keep=1,pool=1.5"), None)], cfg)
    assert res["pairs"] == [[0, 2], [1, 3]]
    assert seen == [(0, 2, 2)] * 3 + [(1, 3, 3)] * 3  # bare, pixer, spread on each pair
    rec = res["per_pair"]["pixer"]
    assert rec["error"] == [[2.0, 20.0], [3.0, 30.0]] and rec["rot"] == [[1.0, 10.0], [1.5, 15.0]]
    assert rec["direction"] == [[0.5, 5.0], [0.75, 7.5]] and rec["inliers"] == [[2, 2], [3, 3]]
    assert rec["coverage"] == [[1, 2], [1, 2]] and rec["keypoints"] == [3, 3] and rec["matches"] == [9, 10]


def test_summary_reads_each_column_of_its_own():
    rec = {"error": [[1.0, 30.0], [4.0, 2.0]], "rot": [[0.5, 1.0], [2.0, 9.0]],
           "direction": [[7.0, 30.0], [3.0, 1.0]], "inliers": [[10, 20], [30, 40]],
           "coverage": [[1, 3], [5, 7]], "keypoints": [100, 300], "matches": [50, 60]}
    s = summary_of(rec, failure_deg=5.0)
    assert s["median_deg"] == 3.0 and s["median_rot_deg"] == 1.5 and s["median_dir_deg"] == 5.0
    assert s["median_inliers"] == 25.0 and s["median_coverage"] == 4.0 and s["keypoints_mean"] == 200.0
    assert s["failure_rate"] == 0.25 and s["cases"] == 4
