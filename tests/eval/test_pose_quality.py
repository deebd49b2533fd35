"""pose_quality: pair poses on a synthetic two-view scene with known R, t, the paired
statistics on hand-made errors, equal counts on real frames, and the CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pixer_cv.eval.pose_quality import (NO_POSE_DEG, Choice, PoseQualityConfig, evaluate_pose_quality,
                                        frame_selections, pair_pose, paired_vs)

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


def _scene(R, t, n=200, seed=0):
    """Points in front of both cameras; x_cur = K X_cur, x_ref = K (R X_cur + t)."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(6, 20, n)]
    Xr = X @ R.T + t
    proj = lambda P: (P @ K.T)[:, :2] / P[:, 2:3]  # noqa: E731
    return proj(Xr), proj(X)


def _rz(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def test_pair_pose_recovers_a_known_motion():
    R, t = _rz(2.0), np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    p_ref, p_cur = _scene(R, t)
    r = pair_pose(p_ref, p_cur, K, R, t, frame=1, config=PoseQualityConfig(seeds=2))
    assert r.error.shape == (2,) and np.all(r.error < 1e-3) and np.all(r.inliers == 200)
    assert np.all(r.coverage >= 1) and r.matches == 200
    wrong_t = np.array([1.0, 0.0, 0.0])  # the truth says x; the points say 0.3x + z
    r = pair_pose(p_ref, p_cur, K, R, wrong_t, frame=1, config=PoseQualityConfig(seeds=1))
    expect = math.degrees(math.acos(0.3 / math.hypot(0.3, 1.0)))
    assert r.direction[0] == pytest.approx(expect, abs=1e-3) and r.error[0] == r.direction[0]


def test_seeds_coverage_and_the_inlier_floor(monkeypatch):
    """Seed 0 is OpenCV's plain run, seed s ≥ 1 the VO's frame_seed(s, frame); coverage counts
    the 64-px cells of the current frame's inliers; fewer inliers than min_inliers is no pose."""
    import pixer_cv.eval.pose_quality as pq
    from pixer_cv.eval.core import frame_seed

    R, t = _rz(1.0), np.array([0.0, 0.0, 1.0])
    p_ref, p_cur = _scene(R, t, n=50, seed=3)
    seen = []
    real = pq.estimate_relative_pose
    monkeypatch.setattr(pq, "estimate_relative_pose", lambda *a, **k: seen.append(k["seed"]) or real(*a, **k))
    r = pair_pose(p_ref, p_cur, K, R, t, frame=7, config=PoseQualityConfig(seeds=3))
    assert seen == [None, frame_seed(1, 7), frame_seed(2, 7)]
    cells = {(int(x) // 64, int(y) // 64) for x, y in p_cur}
    assert r.coverage.tolist() == [len(cells)] * 3
    r = pair_pose(p_ref, p_cur, K, R, t, frame=7, config=PoseQualityConfig(seeds=1, min_inliers=51))
    assert r.error.tolist() == [NO_POSE_DEG] and r.inliers.tolist() == [50]


def test_match_points_by_hand():
    """Binary descriptors: cur = (C, A), ref = (A, B, C) → cross-checked matches cur0↔ref2,
    cur1↔ref0 (distance 0, ties in query order)."""
    from pixer_cv.eval.pose_quality import match_points

    A, B, C = (np.full(32, v, np.uint8) for v in (0, 0x0F, 0xFF))
    ref = (np.array([[0.0, 0], [1, 1], [2, 2]]), np.stack([A, B, C]))
    cur = (np.array([[10.0, 10], [20, 20]]), np.stack([C, A]))
    import cv2

    p_ref, p_cur = match_points(ref, cur, cv2.NORM_HAMMING, PoseQualityConfig())
    assert p_ref.tolist() == [[2, 2], [0, 0]] and p_cur.tolist() == [[10, 10], [20, 20]]
    p_ref, _ = match_points(ref, cur, cv2.NORM_HAMMING, PoseQualityConfig(best_n=1))
    assert p_ref.tolist() == [[2, 2]]
    assert match_points(ref, (cur[0], None), cv2.NORM_HAMMING, PoseQualityConfig())[0].shape == (0, 2)


def test_too_few_points_is_no_pose():
    r = pair_pose(np.zeros((4, 2)), np.ones((4, 2)), K, np.eye(3), np.array([0, 0, 1.0]), 1,
                  PoseQualityConfig(seeds=3))
    assert r.error.tolist() == [NO_POSE_DEG] * 3 and r.inliers.tolist() == [0, 0, 0]


def test_config_pairs_and_refusals():
    assert PoseQualityConfig(step=2).pairs(5) == [(0, 2), (1, 3), (2, 4)]
    assert PoseQualityConfig(step=1, stride=2).pairs(5) == [(0, 1), (2, 3)]
    assert PoseQualityConfig(step=5).pairs(5) == []
    for bad in ({"step": 0}, {"seeds": 0}, {"matcher": "flann"}, {"estimator": "lmeds"},
                {"min_inliers": 4}, {"failure_deg": 180.0}, {"best_n": -1},
                {"matcher": "ratio", "best_n": 300}):
        with pytest.raises(ValueError):
            PoseQualityConfig(**bad)


def test_paired_vs_by_hand():
    """spread errors [[5, 15], [20, 1]], A [[12, 3], [2, 2]] (pairs × seeds): failures (> 10°)
    A 1 of 4, spread 2 of 4; per pair A − spread: 0, −1 → −1/4; medians A 7.5, 2 vs 10, 10.5:
    2 wins → p = 2·¼ = 0.5."""
    row = {"sequence": "s", "pairs": [[0, 1], [1, 2]],
           "per_pair": {"A": {"error": [[12, 3], [2, 2]]}, "spread": {"error": [[5, 15], [20, 1]]}}}
    out = paired_vs([row])["A"]
    assert out["failure_diff"] == -0.25 and out["failure_rate"] == 0.25
    assert out["reference_failure_rate"] == 0.5 and out["cases"] == 4 and out["clusters"] == 2
    assert out["sign_test"] == {"wins": 2, "losses": 0, "ties": 0, "p": 0.5}
    lo, hi = out["interval"]
    assert -0.5 <= lo <= -0.25 <= hi <= 0.0
    # two detectors of one sequence share a pair's cluster: still 2 clusters, 8 cases
    both = paired_vs([row, row])["A"]
    assert both["clusters"] == 2 and both["cases"] == 8 and both["failure_diff"] == -0.25
    other = dict(row, sequence="t")  # another sequence's pairs are other clusters
    assert paired_vs([row, other])["A"]["clusters"] == 4
    with pytest.raises(ValueError, match="frame pairs"):
        paired_vs([{k: v for k, v in row.items() if k != "pairs"}])


def test_clusters_are_frame_pairs_not_pair_indices():
    """Issue #40: two rows of one sequence at steps 1 and 2 — pairs (0,1), (1,2) and (0,2),
    (1,3) — are 4 frame pairs, not 2 clusters merged by pair index (failed before: 2); the
    identity is the sequence's path where a row has one (same name, other path: other pairs)."""
    e = {"A": {"error": [[1.0], [1.0]]}, "spread": {"error": [[1.0], [1.0]]}}
    step1 = {"sequence": "s", "pairs": [[0, 1], [1, 2]], "per_pair": e}
    step2 = {"sequence": "s", "pairs": [[0, 2], [1, 3]], "per_pair": e}
    assert paired_vs([step1, step2])["A"]["clusters"] == 4
    assert paired_vs([step1, dict(step1)])["A"]["clusters"] == 2  # two detectors: shared pairs
    a, b = dict(step1, path="/x/s"), dict(step1, path="/y/s")
    assert paired_vs([a, b])["A"]["clusters"] == 4


def test_pooled_sign_test_is_one_value_per_frame_pair():
    """Issue #40: three detectors on the same two frame pairs are 2 trials, not 6 (failed
    before: 4 wins, 2 losses of 6 trials). Pair (0,1): detector medians A − spread = −1, −1, −1 → a win;
    pair (1,2): −4, +1, +1 (mean −2/3) → a win: 2 wins, p = 2·¼ = 0.5."""
    rows = [{"sequence": "s", "pairs": [[0, 1], [1, 2]],
             "per_pair": {"A": {"error": [[1.0], [a]]}, "spread": {"error": [[2.0], [5.0]]}}}
            for a in (1.0, 6.0, 6.0)]
    assert paired_vs(rows)["A"]["sign_test"] == {"wins": 2, "losses": 0, "ties": 0, "p": 0.5}
    tie = [dict(rows[0], per_pair={"A": {"error": [[1.0], [5.0]]}, "spread": {"error": [[1.0], [5.0]]}})]
    assert paired_vs(tie)["A"]["sign_test"]["ties"] == 2


def test_primary_statistic_failures_at_three_levels_and_power_by_hand():
    """A [[0.5], [29.5]], spread [[1.5], [3.5]] (one seed): log(e + 0.5) differences
    log 1 − log 2 = −ln 2 and log 30 − log 4 = ln 7.5 → mean (ln 7.5 − ln 2)/2 = ½·ln 3.75.
    Failures: > 5° A 1/2, spread 0/2 → +½; > 10° and > 20° the same. Power: per-pair failure
    differences 0, 1, mean ½, C = 2: se = √(2 · (¼ + ¼)) / 2 = ½, mde = 2.8016·½, relative to
    spread's rate 0 → inf."""
    from pixer_cv.eval.pose_stats import Z_ALPHA, Z_POWER

    row = {"sequence": "s", "pairs": [[0, 1], [1, 2]],
           "per_pair": {"A": {"error": [[0.5], [29.5]]}, "spread": {"error": [[1.5], [3.5]]}}}
    out = paired_vs([row], n_boot=500)["A"]
    assert out["log_error_diff"]["mean"] == pytest.approx(0.5 * math.log(3.75), abs=1e-12)
    lo, hi = out["log_error_diff"]["interval"]
    assert lo == pytest.approx(-math.log(2.0), abs=1e-12) and hi == pytest.approx(math.log(7.5), abs=1e-12)
    assert list(out["failure_diffs"]) == ["5", "10", "20"]
    assert all(d["diff"] == 0.5 and d["rate"] == 0.5 and d["reference_rate"] == 0.0
               for d in out["failure_diffs"].values())
    assert out["power"]["mde"] == pytest.approx((Z_ALPHA + Z_POWER) * 0.5, abs=1e-12)
    assert out["power"]["relative"] == math.inf


def test_frames_are_computed_once_at_any_step_and_stride(monkeypatch):
    """Issue #40: a frame's selections are computed once whatever the step and stride (failed
    before: at step 5, 12 frames cost 14 computations — the LRU of step + 2 frames evicted a
    frame before its second pair)."""
    import cv2

    import pixer_cv.eval.pose_quality as pq
    from pixer_cv.policies import parse_policy

    calls = []

    def fake(det, image, choices, rng, prior=None, cell=32, over=None, **kw):
        calls.append(int(image))
        empty = (np.zeros((0, 2)), None)
        return {n: empty for n in ("bare", "pixer", "spread", "random", "ssc", "quadtree")}

    class Seq:
        name, K = "fake", K

        def __init__(self, n):
            self.n = n
            self.poses = [np.r_[np.c_[np.eye(3), [0.0, 0.0, float(i)]], [[0, 0, 0, 1.0]]] for i in range(n)]

        def __len__(self):
            return self.n

        def image(self, i):
            return i

    monkeypatch.setattr(pq, "frame_selections", fake)
    choice = [Choice("pixer", parse_policy("spread:keep=1,pool=1.5"), None)]
    for step, stride, frames in ((5, 1, 12), (2, 3, 12), (1, 1, 6), (3, 2, 11)):
        calls.clear()
        cfg = PoseQualityConfig(step=step, stride=stride, seeds=1)
        res = evaluate_pose_quality(Seq(frames), cv2.ORB_create(50), choice, cfg)
        needed = sorted({f for p in res["pairs"] for f in p})
        assert sorted(calls) == needed, (step, stride)


def test_frame_cache_counts_and_frees():
    """The cache computes each frame once, frees it after its last pair, refuses an unplanned read."""
    from pixer_cv.eval.pose_quality import _Frames

    frames = _Frames(lambda i: {"i": i}, [(0, 5), (1, 6), (5, 10)])
    for i, j in [(0, 5), (1, 6), (5, 10)]:
        assert frames(i) == {"i": i} and frames(j) == {"i": j}
    assert frames.computed == 5 and frames.cache == {}
    with pytest.raises(KeyError):
        frames(0)


def test_pose_quality_and_vo_share_one_estimator_default():
    """Issue #40: pose-quality said "the same estimator as vo" but defaulted to usac while vo
    used ransac (failed before: usac != ransac)."""
    import argparse

    from pixer_cv.cli import pose_quality as cli_pq
    from pixer_cv.cli import vo as cli_vo
    from pixer_cv.eval.core import VOConfig

    assert PoseQualityConfig().estimator == VOConfig().estimator == "ransac"
    defaults = {}
    for mod, cmd in ((cli_pq, "pose-quality"), (cli_vo, "vo")):
        parser = argparse.ArgumentParser()
        sub = parser.add_subparsers()
        mod.register(sub)
        args = parser.parse_args([cmd, "sample"] + (["--out", "x"] if cmd == "pose-quality" else []))
        defaults[cmd] = args.estimator
    assert defaults == {"pose-quality": "ransac", "vo": "ransac"}


def test_pairs_by_baseline_and_controls_config():
    """min_baseline > 0 pairs by GT distance (camera centres 0, 0.04, 0.09, 0.2, 0.25 m, B = 0.1:
    0→3, 1→3, 2→3 (0.11), 3: none (0.05)); the controls must include the reference."""
    class Seq:
        centres = np.array([[0, 0, z] for z in (0.0, 0.04, 0.09, 0.2, 0.25)])

        def __len__(self):
            return 5

    assert PoseQualityConfig(min_baseline=0.1).pairs_of(Seq()) == [(0, 3), (1, 3), (2, 3)]
    assert PoseQualityConfig(step=2).pairs_of(Seq()) == [(0, 2), (1, 3), (2, 4)]
    assert PoseQualityConfig(controls=("SPREAD", "ssc")).controls == ("spread", "ssc")
    for bad in ({"controls": ("ssc",)}, {"controls": ("spread", "score-top")},
                {"controls": ("spread", "spread")}, {"min_baseline": 0.1, "step": 2},
                {"min_baseline": -1.0}):
        with pytest.raises(ValueError):
            PoseQualityConfig(**bad)


@pytest.fixture(scope="module")
def sample4():
    from pixer_cv.cli.pose_quality import cut
    from pixer_cv.data.sequences import load_sequence

    return cut(load_sequence("sample"), (0, 4))


def test_every_selection_keeps_the_bare_count(sample4):
    import cv2

    from pixer_cv.policies import resolve_policy
    from pixer_cv.runtime.pixer import Pixer

    pixer = Pixer.from_pretrained()
    sel = frame_selections(cv2.ORB_create(1000), sample4.image(0),
                           [Choice("pixer", resolve_policy(policy="auto", model=pixer), pixer)],
                           np.random.default_rng(0))
    assert list(sel) == ["bare", "pixer", "spread", "random", "ssc", "quadtree"]
    assert {len(p) for p, _ in sel.values()} == {1000}
    assert all(d.shape == (1000, 32) for _, d in sel.values())
    assert {tuple(p) for p in sel["pixer"][0]} != {tuple(p) for p in sel["bare"][0]}


def test_evaluate_on_real_frames(sample4):
    import cv2

    from pixer_cv.policies import resolve_policy
    from pixer_cv.runtime.pixer import Pixer

    pixer = Pixer.from_pretrained()
    choices = [Choice("pixer", resolve_policy(policy="auto", model=pixer), pixer),
               Choice("half", resolve_policy(policy="spread:keep=1,pool=1.5,rank=response"), pixer)]
    res = evaluate_pose_quality(sample4, cv2.ORB_create(1000), choices, PoseQualityConfig(seeds=2))
    assert res["pairs"] == [[0, 1], [1, 2], [2, 3]]
    assert res["selections"] == ["bare", "pixer", "half", "spread", "random", "ssc", "quadtree"]
    assert np.array(res["per_pair"]["pixer"]["error"]).shape == (3, 2)
    # `half` is the spread control's selection: identical errors, Δ = 0, all ties
    assert res["per_pair"]["half"]["error"] == res["per_pair"]["spread"]["error"]
    assert res["vs_spread"]["half"]["sign_test"]["ties"] == 3
    assert res["summary"]["bare"]["failure_rate"] <= 1.0
    with pytest.raises(ValueError, match="unique"):
        evaluate_pose_quality(sample4, cv2.ORB_create(100), [choices[0], choices[0]])


def test_choices_must_share_the_candidates(sample4):
    import cv2

    from pixer_cv.policies import parse_policy
    from pixer_cv.runtime.pixer import Pixer

    pixer = Pixer.from_pretrained()
    with pytest.raises(ValueError, match="same candidates"):
        frame_selections(cv2.ORB_create(100), sample4.image(0),
                         [Choice("a", parse_policy("spread:keep=1,pool=1.5"), pixer),
                          Choice("b", parse_policy("spread:keep=1,pool=2"), pixer)], np.random.default_rng(0))


def test_parse_candidate():
    from pixer_cv.cli.pose_quality import parse_candidate

    assert parse_candidate("a=auto") == ("a", "auto", None, 1.0)
    assert parse_candidate("b=spread:keep=1,pool=1.5@W.pt") == ("b", "spread:keep=1,pool=1.5", "W.pt", 1.0)
    assert parse_candidate("c=auto@scale=0.5") == ("c", "auto", None, 0.5)
    assert parse_candidate("d=auto@W.pt@scale=0.25") == ("d", "auto", "W.pt", 0.25)
    for bad in ("auto", "=auto", "e=", "f=auto@scale=0", "g=auto@scale=x", "h=auto@a@b"):
        with pytest.raises(ValueError):
            parse_candidate(bad)


def test_cli_writes_the_report_and_refuses_bad_flags(tmp_path, capsys):
    from pixer_cv.cli import main

    out = tmp_path / "pq"
    assert main(["pose-quality", "sample", "--frames", "0:3", "--detectors", "ORB", "--seeds", "1",
                 "--jobs", "1", "--quiet", "--out", str(out),
                 "--candidate", "grid=spread:keep=1,pool=1.5,rank=response"]) == 0
    data = json.loads((out / "pose_quality.json").read_text())
    assert data["rows"][0]["selections"] == ["bare", "default", "pixer", "grid", "spread", "random", "ssc", "quadtree"]
    assert data["meta"]["policy"].startswith("auto = Spread(")
    assert "| kitti00_sample | ORB | grid |" in (out / "pose_quality.md").read_text()
    assert (out / "pose_cdf.png").stat().st_size > 1000
    capsys.readouterr()
    for bad in (["--step", "0"], ["--step", "1,2"], ["--frames", "3:1"], ["--frames", "0:999"],
                ["--candidate", "nopolicy"], ["--candidate", "pixer=auto"], ["--detectors", "NOPE"],
                ["--weights", str(tmp_path / "missing.pt")], ["--detectors", "FAST25"],
                ["--controls", "ssc"], ["--controls", "spread,octree"], ["--detectors", "ORB:nfeatures=x"],
                ["--min-baseline", "0.5", "--step", "2"]):
        assert main(["pose-quality", "sample", "--out", str(out), "--quiet", *bad]) == 2, bad
        assert "error:" in capsys.readouterr().err


def test_cli_budget_detectors_baseline_pairs_and_chosen_controls(tmp_path):
    """A detector configured for a budget (ORB:nfeatures=300), pairs by GT baseline, and the
    controls named on the command line (issue #40): every selection keeps the bare count."""
    from pixer_cv.cli import main

    out = tmp_path / "pq"
    assert main(["pose-quality", "sample", "--frames", "0:4", "--detectors", "ORB:nfeatures=300", "--seeds", "1",
                 "--jobs", "1", "--quiet", "--out", str(out), "--min-baseline", "0.5",
                 "--controls", "spread,quadtree,ssc"]) == 0
    data = json.loads((out / "pose_quality.json").read_text())
    row = data["rows"][0]
    assert row["detector"] == "ORB:nfeatures=300" and row["selections"] == ["bare", "default", "pixer", "spread", "quadtree", "ssc"]
    assert {s["keypoints_mean"] for s in row["summary"].values()} == {300.0}
    assert data["meta"]["min_baseline"] == 0.5 and data["meta"]["estimator"] == "ransac"
    assert row["pairs"] == [[0, 1], [1, 2], [2, 3]]  # KITTI moves ~0.8 m a frame
