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


def test_config_boundaries_and_messages():
    import pytest

    ok = [dict(max_gap=1), dict(coverage_cell=1), dict(failure_deg=0.5), dict(min_inliers=5),
          dict(threshold_px=1e-3), dict(matcher="crosscheck", best_n=1), dict(min_baseline=0.0, step=3)]
    for kw in ok:
        PoseQualityConfig(**kw)
    bad = [(dict(max_gap=0), r"^min_baseline must be >= 0 and max_gap >= 1, got 0.0, 0$"),
           (dict(min_baseline=-0.1), r"^min_baseline must be >= 0 and max_gap >= 1, got -0.1, 30$"),
           (dict(min_baseline=0.1, step=2), "^pairs come from a step or from a baseline: give step or min_baseline, not both$"),
           (dict(matcher="ratio", best_n=1), "^best_n must be >= 0, and is only used by the crosscheck matcher$"),
           (dict(matcher="crosscheck", best_n=-1), "^best_n must be >= 0, and is only used by the crosscheck matcher$"),
           (dict(seeds=0), r"^step, seeds and stride must be >= 1, got 1, 0, 1$"),
           (dict(matcher="flann"), r"^unknown matcher 'flann'; choose from"),
           (dict(estimator="lmeds"), r"^unknown estimator 'lmeds'; choose from"),
           (dict(threshold_px=0.0), "^min_inliers must be >= 5, threshold_px > 0, coverage_cell >= 1$"),
           (dict(coverage_cell=0), "^min_inliers must be >= 5, threshold_px > 0, coverage_cell >= 1$"),
           (dict(min_inliers=4), "^min_inliers must be >= 5, threshold_px > 0, coverage_cell >= 1$"),
           (dict(failure_deg=0.0), r"^failure_deg must be in \(0, 180\), got 0.0$"),
           (dict(failure_deg=180.0), r"^failure_deg must be in \(0, 180\), got 180.0$"),
           (dict(controls=("random",)), r"^controls must be distinct names from .* including 'spread', got \['random'\]$")]
    for kw, msg in bad:
        with pytest.raises(ValueError, match=msg):
            PoseQualityConfig(**kw)


def test_match_points_with_the_fewest_descriptors():
    """Two reference descriptors and one current one are enough for the ratio test; fewer gives
    (0, 2) arrays; the ratio is the config's (0 rejects every match)."""
    from pixer_cv.eval.pose_quality import match_points

    d_ref = np.array([[0] * 32, [255] * 32], np.uint8)
    d_cur = np.array([[0] * 31 + [1]], np.uint8)
    ref = (np.array([[10.0, 20.0], [30.0, 40.0]]), d_ref)
    cur = (np.array([[11.0, 21.0]]), d_cur)
    for matcher in ("ratio", "crosscheck"):
        p_ref, p_cur = match_points(ref, cur, cv2.NORM_HAMMING, PoseQualityConfig(matcher=matcher))
        assert p_ref.tolist() == [[10.0, 20.0]] and p_cur.tolist() == [[11.0, 21.0]]
    p_ref, p_cur = match_points(ref, cur, cv2.NORM_HAMMING, PoseQualityConfig(matcher="ratio", ratio=0.0))
    assert p_ref.shape == (0, 2) and p_cur.shape == (0, 2)
    for r, c in (((ref[0][:1], d_ref[:1]), cur), (ref, (cur[0][:0], d_cur[:0])), ((ref[0], None), cur)):
        p_ref, p_cur = match_points(r, c, cv2.NORM_HAMMING, PoseQualityConfig(matcher="ratio"))
        assert p_ref.shape == (0, 2) and p_cur.shape == (0, 2)


def test_pair_pose_passes_its_settings_and_counts_the_inlier_floor(monkeypatch):
    """The config's prob, threshold and estimator reach the pose core; a seed without a pose
    does not stop the others; exactly min_inliers inliers is a pose."""
    from types import SimpleNamespace

    from pixer_cv.eval.pose_quality import pair_pose

    calls = []

    def fake(p_ref, p_cur, K_, seed=None, prob=None, threshold_px=None, estimator=None):
        calls.append((seed is None, prob, threshold_px, estimator))
        if seed is None:
            return None  # seed 0: no pose
        return SimpleNamespace(R=np.eye(3), t=np.array([0.0, 0.0, 1.0]), n_inliers=5,
                               inliers=np.ones(len(p_cur), bool))

    monkeypatch.setattr(pq, "estimate_relative_pose", fake)
    pts = np.array([[10.0, 10.0], [100.0, 10.0], [10.0, 100.0], [100.0, 100.0], [70.0, 70.0]])
    cfg = PoseQualityConfig(seeds=3, prob=0.99, threshold_px=2.0, estimator="usac", min_inliers=5)
    r = pair_pose(pts, pts, K, np.eye(3), np.array([0.0, 0.0, 1.0]), 4, cfg)
    assert calls == [(True, 0.99, 2.0, "usac"), (False, 0.99, 2.0, "usac"), (False, 0.99, 2.0, "usac")]
    assert r.error.tolist() == [pq.NO_POSE_DEG, 0.0, 0.0] and r.inliers.tolist() == [0, 5, 5]
    assert r.inliers.dtype == np.int64 and r.coverage.dtype == np.int64
    assert r.coverage.tolist() == [0, 4, 4]  # 64-px cells (0,0), (1,0), (0,1), (1,1); (70,70) shares (1,1)


def test_evaluate_passes_one_over_detector_its_prior_seed_and_threshold(monkeypatch):
    """Every frame gets the same over-detector and the caller's prior; the generator is seeded
    with ``seed`` (default 0); progress ticks once per pair; summaries and the paired comparison
    use the config's failure threshold."""
    import pytest

    seen = []

    def fake_frames(det, image, choices, rng, prior=None, cell=32, over=None, **kw):
        seen.append((over, prior, int(rng.integers(1 << 30))))
        return _fake_selections(det, image, choices, rng)

    def fake_pair_pose(p_ref, p_cur, K_, R_gt, t_gt, frame, config):
        e = np.array([7.0, 7.0])  # above 5°, below 10°
        return PairResult(e, e, e, np.array([9, 9]), np.array([1, 1]), 3)

    monkeypatch.setattr(pq, "frame_selections", fake_frames)
    monkeypatch.setattr(pq, "match_points", lambda ref, cur, norm, cfg: (ref[0], cur[0]))
    monkeypatch.setattr(pq, "pair_pose", fake_pair_pose)
    prior, ticks = object(), []
    choice = [Choice("pixer", parse_policy("spread:keep=1,pool=1.5"), None)]
    res = evaluate_pose_quality(_Seq(3), cv2.ORB_create(10), choice, PoseQualityConfig(failure_deg=5.0, seeds=2),
                                prior=prior, progress=ticks.append)
    overs = {id(o) for o, _, _ in seen}
    assert len(seen) == 3 and len(overs) == 1 and seen[0][0] is not None and all(p is prior for _, p, _ in seen)
    first = np.random.default_rng(0)
    assert [d for _, _, d in seen] == [int(first.integers(1 << 30)) for _ in range(3)]
    assert ticks == [1, 1]
    assert res["summary"]["pixer"]["failure_rate"] == 1.0  # 7° fails at 5°
    assert res["vs_spread"]["pixer"]["failure_rate"] == 1.0
    seen.clear()
    evaluate_pose_quality(_Seq(3), cv2.ORB_create(10), choice, PoseQualityConfig(seeds=2), seed=4)
    other = np.random.default_rng(4)
    assert [d for _, _, d in seen] == [int(other.integers(1 << 30)) for _ in range(3)]
    with pytest.raises(ValueError, match=r"^pose quality needs at least one PIXER choice \(the policy\)$"):
        evaluate_pose_quality(_Seq(3), cv2.ORB_create(10), [], PoseQualityConfig())
    for name in ("bare", "position-prior", "spread"):
        with pytest.raises(ValueError, match=r"^choice names must be unique and not a control's"):
            evaluate_pose_quality(_Seq(3), cv2.ORB_create(10), [Choice(name, choice[0].policy, None)], PoseQualityConfig())
    with pytest.raises(ValueError, match=r"^fake: 1 frames give no pair at step 1$"):
        evaluate_pose_quality(_Seq(1), cv2.ORB_create(10), choice, PoseQualityConfig())


def test_paired_vs_resamples_as_told_and_refuses_empty_input():
    import pytest

    from pixer_cv.eval.pose_quality import paired_vs
    from pixer_cv.eval.pose_stats import cluster_bootstrap, log_error

    rows = [{"sequence": "s", "pairs": [[0, 1], [1, 2], [2, 3]],
             "per_pair": {"spread": {"error": [[1.0, 2.0], [3.0, 30.0], [5.0, 1.0]]},
                          "pixer": {"error": [[2.0, 1.0], [1.0, 40.0], [20.0, 1.0]]}}}]
    got = paired_vs(rows, n_boot=7)["pixer"]
    a, b = np.array(rows[0]["per_pair"]["pixer"]["error"]), np.array(rows[0]["per_pair"]["spread"]["error"])
    logs = (log_error(a) - log_error(b)).sum(axis=1)
    mean, lo, hi = cluster_bootstrap(logs, [2, 2, 2], n_boot=7)
    assert got["log_error_diff"] == {"mean": mean, "interval": [lo, hi]}
    d10 = ((a > 10).sum(axis=1) - (b > 10).sum(axis=1)).astype(float)
    assert got["interval"] == list(cluster_bootstrap(d10, [2, 2, 2], n_boot=7)[1:])
    with pytest.raises(ValueError, match="^paired_vs needs at least one row$"):
        paired_vs([])
    with pytest.raises(ValueError, match=r"^row 's': needs its frame pairs, one per error row$"):
        paired_vs([{**rows[0], "pairs": [[0, 1]]}])
