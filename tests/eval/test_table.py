from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences import load_sequence
from pixer_cv.eval.table import COLUMNS, VARIANTS, run_table


class _Feat:
    def __init__(self, mask):
        self.mask = mask


class _FakePixer:
    """Stands in for pixer_cv.wrap: keeps keypoints in the upper 60 % of the image."""

    def __init__(self, det):
        self.det = det
        self.last_featureness = None

    def detectAndCompute(self, image, mask):
        keep = np.zeros(image.shape, np.uint8)
        keep[: int(0.6 * image.shape[0])] = 255
        self.last_featureness = _Feat(keep)
        kps, des = self.det.detectAndCompute(image, None)
        idx = [i for i, kp in enumerate(kps) if keep[int(kp.pt[1]), int(kp.pt[0])]]
        return [kps[i] for i in idx], des[idx]

    def defaultNorm(self):
        return self.det.defaultNorm()


def fake_make_detector(name: str, pixer: bool):
    assert name == "ORB"
    det = cv2.ORB_create(800)
    return _FakePixer(det) if pixer else det


def test_run_table_writes_files(tmp_path):
    seq = load_sequence("sample", max_frames=6)
    rows = run_table([seq], ["ORB"], tmp_path / "out", make_detector=fake_make_detector, seeds=2, variants=VARIANTS)
    assert [r.variant for r in rows] == ["baseline", "default", "pixer", "random", "response", "spread", "ssc", "quadtree"]
    base, dflt, pix, rnd, rsp, spr, ssc, quad = rows
    assert dflt.kp_mean == pix.kp_mean  # the fake wraps both alike
    assert ssc.kp_mean == pytest.approx(pix.kp_mean, rel=0.02)  # issue #40: the count holds
    assert quad.kp_mean == pytest.approx(pix.kp_mean, rel=0.02)
    assert pix.kp_mean < base.kp_mean
    ratio = pix.kp_mean / base.kp_mean
    assert rnd.keep_ratio == pytest.approx(ratio)
    assert rnd.kp_mean == pytest.approx(pix.kp_mean, rel=0.02)
    assert rsp.kp_mean == pytest.approx(pix.kp_mean, rel=0.02)
    assert spr.kp_mean == pytest.approx(pix.kp_mean, rel=0.02)
    assert base.kp_reduction_pct == pytest.approx(0.0)
    assert pix.kp_reduction_pct == pytest.approx(100 * (1 - ratio))
    assert all(len(r.seeds) == 2 for r in rows)
    assert pix.seeds[0].mask_area_pct == pytest.approx(60.0, abs=0.5)

    with open(tmp_path / "out" / "table.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        got = list(reader)
        assert reader.fieldnames[: len(COLUMNS)] == [k for k, _ in COLUMNS]
    assert len(got) == 8 and got[0]["sequence"] == seq.name and got[1]["variant"] == "default" and got[2]["variant"] == "pixer"
    assert float(got[0]["rmse_m"]) == pytest.approx(base.rmse_m)
    md = (tmp_path / "out" / "table.md").read_text()
    header = md.splitlines()[0]
    for _, h in COLUMNS:
        assert h in header
    assert "KP reduction %" in header and md.count("\n| ") >= 4


def test_run_table_validates():
    with pytest.raises(ValueError, match="variants"):
        run_table([], ["ORB"], "/tmp/unused", variants=("baseline", "bogus"))
    with pytest.raises(ValueError, match="controls need"):
        run_table([], ["ORB"], "/tmp/unused", variants=("baseline", "random"))


@pytest.mark.slow
def test_parallel_jobs_give_the_same_rows(tmp_path):
    seq = load_sequence("sample", max_frames=5)
    serial = run_table([seq], ["ORB"], tmp_path / "a", make_detector=fake_make_detector, seeds=1)
    parallel = run_table([seq], ["ORB"], tmp_path / "b", make_detector=fake_make_detector, seeds=1, jobs=2)
    assert [(r.variant, r.rmse_m, r.kp_mean) for r in serial] == [(r.variant, r.rmse_m, r.kp_mean) for r in parallel]


def test_keep_all_controls_reuse_the_baseline(tmp_path):
    """When PIXER keeps every keypoint the equal-count controls are the baseline run itself."""
    seq = load_sequence("sample", max_frames=5)
    calls = []

    def make(name, pixer):
        calls.append(pixer)
        return cv2.ORB_create(500)  # "pixer" variant identical to the baseline: keep ratio 1

    rows = run_table([seq], ["ORB"], tmp_path / "o", make_detector=make, seeds=2, variants=VARIANTS)
    base, dflt, pix, rnd, rsp, spr, ssc, quad = rows
    assert dflt.rmse_m == base.rmse_m
    assert rnd.keep_ratio == 1.0
    assert all(r.seeds is base.seeds for r in (rnd, rsp, spr, ssc, quad))
    assert rnd.rmse_m == base.rmse_m and pix.rmse_m == base.rmse_m
    assert calls.count(False) == 1  # one recorded detection pass of the bare detector


def test_cli_table_variants(tmp_path):
    from pixer_cv.cli import main

    assert main(["table", "sample", "--max-frames", "4", "--seeds", "1", "--quiet",
                 "--variants", "baseline", "--out", str(tmp_path / "t")]) == 0
    rows = list(csv.DictReader(open(tmp_path / "t" / "table.csv", newline="")))
    assert [r["variant"] for r in rows] == ["baseline"]
    assert main(["table", "sample", "--max-frames", "4", "--quiet", "--variants", "baseline,bogus",
                 "--out", str(tmp_path / "u")]) == 2


def test_longest_blocks_are_scheduled_first():
    from pixer_cv.eval.table import block_cost

    long_seq, short_seq = list(range(700)), list(range(200))
    assert block_cost(long_seq, "ORB") == 700.0 and block_cost(short_seq, "FAST") == 200.0
    assert block_cost(short_seq, "ALIKED") == 400.0  # learned: frames doubled
