"""hpatches_stats and hpatches_report: summaries and paired differences on hand-made per-pair
records (3 sequences = 3 clusters, a tie at the 3-px homography threshold, a pair without
matches, a pair without an estimate), the Markdown table and the plots."""
from __future__ import annotations

import math
import random
import re
import sys

import pytest

from pixer_cv.eval.hpatches_stats import aggregate, corner_auc, pair_values, paired, summarise
from pixer_cv.eval.pose_stats import cluster_bootstrap


def rec(matches, correct, err, rep, kp=(100, 100)):
    correct = [correct] * 10 if isinstance(correct, int) else correct
    return {"keypoints": list(kp), "repeatability": rep, "overlap": 0,
            "matchers": {"mnn": {"matches": matches, "correct": correct, "corner_error": err}}}


def row(seq, det, spread, pixer):
    kind = "viewpoint" if seq.startswith("v_") else "illumination"
    return {"sequence": seq, "kind": kind, "detector": det, "selections": ["pixer", "spread"],
            "per_pair": {"spread": spread, "pixer": pixer}}


ROWS = [
    row("v_a", "ORB",
        [rec(10, 5, 2.0, 0.5), rec(0, 0, None, 0.2, (100, 80))],
        [rec(10, 8, 4.0, 0.6), rec(4, [0, 0, 2, 2, 2, 2, 2, 2, 2, 2], 1.0, 0.4)]),
    row("v_b", "ORB", [rec(20, 10, 0.5, 0.7)], [rec(20, 5, 6.0, 0.5)]),
    row("i_c", "ORB", [rec(5, 5, 3.0, 0.9)], [rec(5, 0, None, 0.9)]),
]


def test_corner_auc_by_hand():
    """LightGlue's curve: (0, 0), (e_k, k/N) for the errors below t, then flat to t; the area
    divided by t.

    [0.5, 2, ∞] (N = 3):
      t = 1: points (0, 0), (0.5, 1/3), (1, 1/3): 0.5·(1/3)/2 + 0.5·(2/3)/2 = 1/12 + 1/6 = 1/4.
      t = 3: (0, 0), (0.5, 1/3), (2, 2/3), (3, 2/3): 1/12 + 1.5·(1)/2 + 1·(4/3)/2 = 18/12; /3 = 1/2.
      t = 5: 1/12 + 3/4 + 3·(4/3)/2 = 34/12; /5 = 17/30.
    """
    auc = corner_auc([0.5, 2.0, math.inf])
    assert list(auc) == ["1", "3", "5"]
    assert auc == pytest.approx({"1": 1 / 4, "3": 1 / 2, "5": 17 / 30}, abs=1e-15)
    assert corner_auc([2.0, math.inf, 0.5]) == auc  # the order of the pairs does not matter
    from pixer_cv.eval.pose_stats import pose_auc

    assert list(auc.values()) == list(pose_auc([0.5, 2.0, math.inf], (1, 3, 5)).values())


def test_corner_auc_boundaries_ties_and_extremes():
    # an error exactly at t adds nothing below t: [1, 3] (N = 2)
    #   t = 1: no error below 1: 0;  t = 3: (0, 0), (1, 1/2), (3, 1/2): 1/4 + 2·(1)/2 = 5/4, /3 = 5/12;
    #   t = 5: (0, 0), (1, 1/2), (3, 1), (5, 1): 1/4 + 2·(3/2)/2 + 2·2/2 = 15/4, /5 = 3/4
    assert corner_auc([1.0, 3.0]) == pytest.approx({"1": 0.0, "3": 5 / 12, "5": 3 / 4}, abs=1e-15)
    # just below t it counts: [1 - 1e-9, 3] at t = 1: (1 - 1e-9)·(1/2)/2 + 1e-9·1/2 ≈ 1/4
    assert corner_auc([1.0 - 1e-9, 3.0], (1,))["1"] == pytest.approx(1 / 4, abs=1e-8)
    # ties are zero-width steps: [2, 2, 4] at t = 3: (0, 0), (2, 1/3), (2, 2/3), (3, 2/3):
    # 2·(1/3)/2 + 0 + 1·(4/3)/2 = 1/3 + 2/3 = 1; /3 = 1/3
    assert corner_auc([2.0, 4.0, 2.0], (3,)) == pytest.approx({"3": 1 / 3}, abs=1e-15)
    # every error below t: the curve reaches 1 and stays there: [0.5] at t = 1: 0.25 + 0.5 = 0.75
    assert corner_auc([0.5], (1,)) == {"1": 0.75}
    assert corner_auc([math.inf] * 4) == {"1": 0.0, "3": 0.0, "5": 0.0}  # all failures
    assert corner_auc([0.0] * 3) == {"1": 1.0, "3": 1.0, "5": 1.0}  # all perfect
    assert corner_auc([]) == {"1": 0.0, "3": 0.0, "5": 0.0}
    errs = [random.Random(0).uniform(0, 8) for _ in range(50)] + [math.inf] * 5
    assert all(0.0 <= v <= 1.0 for v in corner_auc(errs, (0.5, 1, 3, 5, 20)).values())
    for bad in ([1.0, float("nan")], [-0.1]):
        with pytest.raises(ValueError, match="corner errors must be >= 0"):
            corner_auc(bad)
    for t in (0, -1, math.inf):
        with pytest.raises(ValueError, match="thresholds must be finite and > 0"):
            corner_auc([1.0], (t,))


def test_pair_values_by_hand():
    v = pair_values(ROWS[0]["per_pair"]["spread"], "mnn")
    assert v["mma"][:, 2].tolist() == [0.5, 0.0]  # no matches: 0
    assert v["homography"].tolist() == [[0, 1, 1], [0, 0, 0]]  # 2 px: within 3 and 5; no estimate
    assert v["keypoints"].tolist() == [100.0, 90.0] and v["matches"].tolist() == [10, 0]
    assert pair_values(ROWS[2]["per_pair"]["spread"], "mnn")["homography"].tolist() == [[0, 1, 1]]  # 3 ≤ 3


def test_summarise_by_hand():
    s = summarise(ROWS[:2], "mnn", "pixer")
    assert s["pairs"] == 3 and s["sequences"] == 2 and s["keypoints"] == 100.0
    assert s["matches"] == pytest.approx(34 / 3, abs=1e-12)
    assert s["mma"]["3"] == pytest.approx((0.8 + 0.5 + 0.25) / 3, abs=1e-12)
    assert s["mma"]["1"] == pytest.approx((0.8 + 0.0 + 0.25) / 3, abs=1e-12)
    assert s["homography"] == pytest.approx({"1": 1 / 3, "3": 1 / 3, "5": 2 / 3}, abs=1e-12)
    # corner errors pooled over the 3 pairs: [4, 1] and [6] (N = 3), LightGlue's curve:
    #   t = 1: no error below 1: 0;  t = 3: (0, 0), (1, 1/3), (3, 1/3): 1/6 + 2/3 = 5/6, /3 = 5/18
    #   t = 5: (0, 0), (1, 1/3), (4, 2/3), (5, 2/3): 1/6 + 3/2 + 2/3 = 7/3, /5 = 7/15
    assert s["homography_auc"] == pytest.approx({"1": 0.0, "3": 5 / 18, "5": 7 / 15}, abs=1e-12)
    # a pair without an estimate is an infinite error: i_c's pixer alone → 0; its spread (3 px) alone
    assert summarise(ROWS[2:], "mnn", "pixer")["homography_auc"] == {"1": 0.0, "3": 0.0, "5": 0.0}
    assert summarise(ROWS[2:], "mnn", "spread")["homography_auc"] == pytest.approx(
        {"1": 0.0, "3": 0.0, "5": 7 / 10}, abs=1e-12)  # [3]: nothing below 1 or 3; (1.5 + 2)/5 at 5
    assert s["repeatability"] == pytest.approx(0.5, abs=1e-12)


def test_paired_by_hand_three_clusters():
    """Per-sequence sums of pixer − spread: MMA@3 v_a 0.3 + 0.5, v_b −0.25, i_c −1; H@3 v_a
    −1 + 1, v_b −1, i_c −1 (3 px passes spread, no estimate fails pixer); rep v_a 0.1 + 0.2,
    v_b −0.2, i_c 0."""
    p = paired(ROWS, "mnn", "pixer")
    keys = ["i_c", "v_a", "v_b"]
    counts = [1, 2, 1]
    for q, sums in (("mma", [-1.0, 0.8, -0.25]), ("homography", [-1.0, 0.0, -1.0]),
                    ("repeatability", [0.0, 0.3, -0.2])):
        mean, lo, hi = cluster_bootstrap(sums, counts)
        assert p[q]["diff"] == pytest.approx(sum(sums) / 4, abs=1e-12) == pytest.approx(mean, abs=1e-12)
        assert p[q]["interval"] == pytest.approx([lo, hi], abs=1e-12) and lo <= p[q]["diff"] <= hi
        assert p[q]["clusters"] == p[q]["sequences"] == len(keys) and p[q]["pairs"] == 4
    assert p["mma"]["diff"] == pytest.approx(-0.45 / 4, abs=1e-12)


def test_paired_without_an_interval_below_three_sequences():
    """Two sequences (v_a, v_b) and one (v_b): the per-pair mean difference by hand, the
    interval None (a bootstrap over 1 or 2 clusters is not an interval) beside the count.
    MMA@3 pixer − spread: v_a 0.3 + 0.5, v_b −0.25 → 0.55 / 3; H@3 v_a −1 + 1, v_b −1 → −1/3;
    rep v_a 0.1 + 0.2, v_b −0.2 → 0.1 / 3."""
    p = paired(ROWS[:2], "mnn", "pixer")
    for q, diff in (("mma", 0.55 / 3), ("homography", -1 / 3), ("repeatability", 0.1 / 3)):
        assert p[q]["diff"] == pytest.approx(diff, abs=1e-12)
        assert p[q]["interval"] is None and p[q]["clusters"] == p[q]["sequences"] == 2 and p[q]["pairs"] == 3
    p = paired(ROWS[1:2], "mnn", "pixer")
    assert p["mma"]["diff"] == pytest.approx(-0.25, abs=1e-12) and p["homography"]["diff"] == -1.0
    assert all(p[q]["interval"] is None and p[q]["clusters"] == 1 for q in p)


def test_aggregate_groups_detectors_and_sequences():
    rows = ROWS + [row("v_b", "SIFT", [rec(20, 10, 0.5, 0.7)], [rec(20, 5, 6.0, 0.5)])]
    agg = aggregate(rows, ["mnn"], n_boot=200)
    assert list(agg["summary"]) == ["viewpoint", "illumination", "all"]
    assert list(agg["summary"]["viewpoint"]) == ["ORB", "SIFT", "all"]
    assert agg["summary"]["viewpoint"]["SIFT"]["mnn"]["pixer"]["pairs"] == 1
    assert agg["summary"]["all"]["all"]["mnn"]["spread"]["pairs"] == 5
    vs = agg["vs_spread"]["all"]["all"]["mnn"]
    assert list(vs) == ["pixer"] and vs["pixer"]["mma"]["clusters"] == 3  # sequences, not rows
    assert vs["pixer"]["mma"]["diff"] == pytest.approx(-0.7 / 5, abs=1e-12)
    assert agg["by_sequence"]["v_b"]["SIFT"]["mnn"]["pixer"]["mma"]["3"] == 0.25
    # one kind: no group "all" (it would equal "viewpoint"); one detector: no detector "all"
    only_v = aggregate(ROWS[:2], ["mnn"], n_boot=50)
    assert list(only_v["summary"]) == ["viewpoint"] == list(only_v["vs_spread"])
    assert list(only_v["summary"]["viewpoint"]) == ["ORB"] == list(only_v["vs_spread"]["viewpoint"])
    only_i = aggregate([ROWS[2], row("i_c", "SIFT", [rec(5, 5, 3.0, 0.9)], [rec(5, 0, None, 0.9)])], ["mnn"], n_boot=50)
    assert list(only_i["summary"]) == ["illumination"] and list(only_i["summary"]["illumination"]) == ["ORB", "SIFT", "all"]
    with pytest.raises(ValueError, match="no HPatches rows"):
        aggregate([], ["mnn"])


def test_markdown_and_plots(tmp_path, monkeypatch):
    from pixer_cv.eval.hpatches_report import markdown, mma_plots

    agg = aggregate(ROWS, ["mnn"], n_boot=50)
    meta = {"policy": "auto", "detectors": ["ORB"], "sequences": "v_,i_", "n_sequences": 3,
            "kinds_found": ["viewpoint", "illumination"], "kinds_absent": [], "prefixes_absent": [],
            "max_pairs": 0, "matchers": ["mnn"], "eps": 3.0}
    text = markdown(agg, meta)
    assert "sequences v_,i_ (3 found; kinds found: viewpoint, illumination), " in text
    assert "`mnn` = mutual nearest neighbours" in text and "H_1_k maps image-1 pixel coordinates" in text
    # every row carries its sequence count beside its pair count
    assert "| group | detector | matcher | selection | sequences | pairs | KP |" in text
    assert "| viewpoint | ORB | mnn | pixer | 2 | 3 | 100 | 11 | 0.350 | 0.517 |" in text
    # H@1/3/5 then the corner-error AUC@1/3/5 (0, 5/18 = 0.278, 7/15 = 0.467) per row
    assert "| H@1 | H@3 | H@5 | AUC@1 | AUC@3 | AUC@5 | rep |" in text and "LightGlue's homography AUC" in text
    assert "| 0.333 | 0.333 | 0.667 | 0.000 | 0.278 | 0.467 | 0.500 |" in text
    assert "| illumination | ORB | mnn | pixer | 1 | 1 | 100 | 5 |" in text
    assert "| all | ORB | mnn | spread | 3 | 4 |" in text and "| v_b | ORB | mnn | 0.250 | 0.500 |" in text
    assert "| all | all |" not in text and "| viewpoint | all |" not in text  # one detector: no pooled copy
    # intervals only with >= 3 sequences: viewpoint has 2 (Δ MMA@3 = 0.55 / 3), illumination 1
    # (i_c: MMA@3 0 vs 1, H@3 no estimate vs 3 px, rep 0.9 vs 0.9), all 3
    assert "only with >= 3 sequences (else n/a and the count)" in text
    assert "| +18.3 [n/a (2 sequences)] | -33.3 [n/a (2 sequences)] | +3.3 [n/a (2 sequences)] |" in text
    assert "| -100.0 [n/a (1 sequence)] | -100.0 [n/a (1 sequence)] | +0.0 [n/a (1 sequence)] |" in text
    pooled = next(line for line in text.splitlines() if line.startswith("| all | ORB | mnn | pixer |"))
    assert "n/a" not in pooled and re.search(r"\| [+-]\d+\.\d \[[+-]\d+\.\d, [+-]\d+\.\d\] \|$", pooled)
    paths = mma_plots(agg, tmp_path)
    assert [p.name for p in paths] == ["mma_ORB.png"] and all(p.stat().st_size for p in paths)
    two = aggregate(ROWS + [row("v_b", "SIFT", [rec(20, 10, 0.5, 0.7)], [rec(20, 5, 6.0, 0.5)])], ["mnn"], n_boot=50)
    (tmp_path / "two").mkdir()
    paths = mma_plots(two, tmp_path / "two")
    assert sorted(p.name for p in paths) == ["mma_ORB.png", "mma_SIFT.png", "mma_all.png"]
    # one kind: the "all" group is not printed (it would repeat the viewpoint rows)
    one = markdown(aggregate(ROWS[:2], ["mnn"], n_boot=50), {**meta, "n_sequences": 2, "kinds_found": ["viewpoint"],
                                                             "kinds_absent": ["illumination"], "prefixes_absent": ["i_"]})
    assert "| viewpoint | ORB | mnn | pixer |" in one and "| all |" not in one
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert mma_plots(agg, tmp_path / "none") == []


def test_refusals():
    with pytest.raises(ValueError, match="no rows to summarise"):
        summarise([], "mnn", "pixer")
    with pytest.raises(ValueError, match="no pairs to compare 'pixer' with 'spread'"):
        paired([row("v_a", "ORB", [], [])], "mnn", "pixer")
