from __future__ import annotations

import json

import pytest

from pixer_cv.cli import main


def test_vo_sample_json(tmp_path, capsys):
    out = tmp_path / "o.json"
    rc = main(
        ["vo", "sample", "--detector", "ORB", "--no-pixer", "--max-frames", "10", "--seeds", "2",
         "--json", str(out), "--quiet"]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("sequence", "detector", "pixer", "frames", "rmse_m", "kp_mean",
                "frame_ms_median", "seeds", "rpe_rot_deg", "rpe_trans_dir_deg", "per_seed"):
        assert key in data
    assert data["pixer"] is False and data["frames"] == 10 and data["seeds"] == 2
    assert len(data["per_seed"]) == 2
    assert 0 <= data["rmse_m"] < 2.0
    assert "ATE RMSE" in capsys.readouterr().out


def test_vo_control_and_plot_message(tmp_path, capsys):
    pytest.importorskip("tqdm")
    rc = main(
        ["vo", "sample", "--detector", "ORB", "--no-pixer", "--max-frames", "4", "--seeds", "1",
         "--control", "response:0.5", "--plot", str(tmp_path / "p.png"), "--quiet"]
    )
    assert rc == 0
    captured = capsys.readouterr()
    try:
        import matplotlib  # noqa: F401

        assert (tmp_path / "p.png").is_file()
    except ImportError:
        assert "matplotlib" in captured.err


def test_vo_errors(tmp_path, capsys):
    assert main(["vo", str(tmp_path / "missing"), "--no-pixer", "--quiet"]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["vo", "sample", "--no-pixer", "--control", "bogus", "--quiet"]) == 2


def test_table_cli(tmp_path, monkeypatch):
    from pixer_cv.eval import table

    def fake(name, pixer, **kw):
        import cv2

        return cv2.ORB_create(300 if pixer else 600)

    monkeypatch.setattr(table, "default_make_detector", fake)
    rc = main(["table", "sample", "--detectors", "ORB", "--seeds", "1", "--max-frames", "4",
               "--out", str(tmp_path / "t"), "--quiet"])
    assert rc == 0
    assert (tmp_path / "t" / "table.md").is_file() and (tmp_path / "t" / "table.csv").is_file()
