"""``pixer-cv demo`` and ``pixer-cv validate`` end to end (small settings)."""
from __future__ import annotations

import json

import cv2

from pixer_cv.cli import main


def test_demo_writes_the_table_and_overlays(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--detectors", "ORB", "--seeds", "1", "--out", str(out), "--quiet"]) == 0
    text = (out / "table.md").read_text()
    variants = [line.split("|")[3].strip() for line in text.splitlines() if "kitti00_sample" in line]
    assert variants == ["baseline", "default", "pixer", "random", "response", "spread"]
    for name in ("P", "U", "F"):
        img = cv2.imread(str(out / f"frame0_{name}.png"))
        assert img is not None and img.shape == (376, 1241, 3)
        # the legend's swatches (bottom-left, white-framed) say which colour means what
        assert (img[376 - 26, 8] == 255).all() and (img[376 - 48, 8] == 255).all()
    printed = capsys.readouterr().out
    assert "wrote" in printed
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "no trajectory plot" in printed
    else:
        plot = cv2.imread(str(out / "trajectory.png"))
        assert plot is not None and plot.shape[0] > 300 and "trajectory.png" in printed


def test_validate_reports_stage1_metrics(tmp_path, capsys):
    from pixer_cv.data.sequences import sample_path
    from pixer_cv.runtime.weights import pretrained_path

    weights, _ = pretrained_path("default")
    target = tmp_path / "v.json"
    assert main(["validate", "--weights", str(weights), "--data", str(sample_path() / "images"),
                 "--pairs", "3", "--json", str(target)]) == 0
    result = json.loads(target.read_text())
    silk, orb = result["stage1"]["SILK (pixer_cv stage 1)"], result["stage1"]["ORB"]
    for r in (silk, orb):
        assert 0.0 <= r["mma@3px"] <= 1.0 and r["matches_mean"] > 0
    assert orb["mma@3px"] > 0.2          # real pairs of real images: ORB matches many
    assert result["held_out_images"] >= 1
