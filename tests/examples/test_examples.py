"""Every drop-in example runs on the bundled sample and prints sane numbers, bare and wrapped."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import cv2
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
    assert set(out) == {"bare", "pixer"}
    for r in out.values():
        assert 0 < r["ate_m"] < 1.5      # 30.5 m of trajectory
        assert r["detections"] >= 1
    assert out["pixer"]["keypoints_per_detection"] < out["bare"]["keypoints_per_detection"]
    assert "pixer  ATE" in capsys.readouterr().out


def test_two_view_example(examples):
    out = examples("two_view").main(None, 5)
    for r in out.values():
        assert r["inliers"] > 30 and 0 < r["inlier_ratio"] <= 1
        assert r["rot_err_deg"] < 2.0
    assert out["pixer"]["keypoints"] == out["bare"]["keypoints"]  # the count the client configured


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
