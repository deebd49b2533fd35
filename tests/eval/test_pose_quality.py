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
    row = {"sequence": "s", "per_pair": {"A": {"error": [[12, 3], [2, 2]]}, "spread": {"error": [[5, 15], [20, 1]]}}}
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
    assert list(sel) == ["bare", "pixer", "spread", "random"]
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
    assert res["selections"] == ["bare", "pixer", "half", "spread", "random"]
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
    assert data["rows"][0]["selections"] == ["bare", "pixer", "grid", "spread", "random"]
    assert data["meta"]["policy"].startswith("auto = Spread(")
    assert "| kitti00_sample | ORB | grid |" in (out / "pose_quality.md").read_text()
    assert (out / "pose_cdf.png").stat().st_size > 1000
    capsys.readouterr()
    for bad in (["--step", "0"], ["--step", "1,2"], ["--frames", "3:1"], ["--frames", "0:999"],
                ["--candidate", "nopolicy"], ["--candidate", "pixer=auto"], ["--detectors", "NOPE"],
                ["--weights", str(tmp_path / "missing.pt")], ["--detectors", "FAST25"]):
        assert main(["pose-quality", "sample", "--out", str(out), "--quiet", *bad]) == 2, bad
        assert "error:" in capsys.readouterr().err
