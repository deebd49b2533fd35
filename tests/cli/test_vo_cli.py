from __future__ import annotations

import json

import pytest

from pixer_cv.cli import main


def test_vo_sample_json(tmp_path, capsys):
    out = tmp_path / "o.json"
    rc = main(
        ["vo", "sample", "--detector", "ORB", "--bare", "--max-frames", "10", "--seeds", "2",
         "--json", str(out), "--quiet"]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("sequence", "detector", "wrapped", "frames", "rmse_m", "kp_mean",
                "frame_ms_median", "seeds", "rpe_rot_deg", "rpe_trans_dir_deg", "per_seed"):
        assert key in data
    assert data["wrapped"] is False and data["frames"] == 10 and data["seeds"] == 2
    assert len(data["per_seed"]) == 2
    # measured (OpenCV 4.14, 2026-12-15): 0.090 m over 9.6 m, RPE rot 0.287 deg; the tolerance
    # covers other OpenCV builds, not a broken pose chain (inverted composition: > 1 m)
    assert data["rmse_m"] == pytest.approx(0.090, abs=0.05)
    assert data["rpe_rot_deg"] == pytest.approx(0.287, abs=0.15)
    assert data["kp_mean"] == 2000
    assert "ATE RMSE" in capsys.readouterr().out


def test_vo_control_and_plot_message(tmp_path, capsys):
    pytest.importorskip("tqdm")
    rc = main(
        ["vo", "sample", "--detector", "ORB", "--max-frames", "4", "--seeds", "1",
         "--control", "response:0.5", "--plot", str(tmp_path / "p.png"), "--quiet",
         "--json", str(tmp_path / "c.json")]
    )
    assert rc == 0
    assert json.loads((tmp_path / "c.json").read_text())["kp_mean"] == 1000   # half of 2000
    captured = capsys.readouterr()
    try:
        import matplotlib  # noqa: F401

        assert (tmp_path / "p.png").is_file()
    except ImportError:
        assert "matplotlib" in captured.err


def test_vo_errors(tmp_path, capsys):
    assert main(["vo", str(tmp_path / "missing"), "--bare", "--quiet"]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["vo", "sample", "--control", "bogus", "--quiet"]) == 2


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
    text = (tmp_path / "t" / "table.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| sample") or "kitti00" in line]
    assert len(rows) == 4  # baseline, pixer, random, response
    # the controls keep PIXER's count (300 of 600)
    import csv

    with open(tmp_path / "t" / "table.csv") as fh:
        kp = {r["variant"]: float(r["kp_mean"]) for r in csv.DictReader(fh)}
    assert kp["baseline"] == 600 and kp["pixer"] == kp["random"] == kp["response"] == 300


def test_vo_klt_frontend(tmp_path):
    out = tmp_path / "k.json"
    assert main(["vo", "sample", "--detector", "FAST", "--frontend", "klt", "--bare",
                 "--max-frames", "12", "--seeds", "2", "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["frontend"] == "klt"
    # measured: 0.028 m, FAST threshold 20 finds ~4800 keypoints per detection on the sample
    assert data["rmse_m"] == pytest.approx(0.028, abs=0.03)
    assert data["kp_mean"] > 3000
    assert main(["vo", "sample", "--frontend", "klt", "--order", "distance", "--quiet"]) == 2


def test_vo_weights_option(tmp_path, capsys):
    assert main(["vo", "sample", "--weights", str(tmp_path / "none.pt"), "--quiet"]) == 2
    assert "not found" in capsys.readouterr().err


def test_vo_control_names_the_control_not_pixer(tmp_path, capsys):
    """Issue #33 item 6: a control run is not reported as a PIXER run."""
    import json

    from pixer_cv.cli import main

    out = tmp_path / "c.json"
    assert main(["vo", "sample", "--detector", "ORB", "--max-frames", "3", "--seeds", "1", "--quiet",
                 "--control", "spread:1", "--json", str(out)]) == 0
    line = capsys.readouterr().out
    assert "ORB control spread:1 |" in line and "PIXER" not in line
    summary = json.loads(out.read_text())
    assert summary["wrapped"] is False and summary["variant"] == "control spread:1"
    assert main(["vo", "sample", "--detector", "ORB", "--max-frames", "3", "--seeds", "1", "--quiet",
                 "--bare", "--json", str(out)]) == 0
    assert "ORB bare |" in capsys.readouterr().out and json.loads(out.read_text())["variant"] == "bare"


def test_vo_control_draws_from_the_candidates_not_the_wrapped_output(tmp_path):
    """`vo --control spread:1` returns the bare count chosen by response from the over-detected
    candidates (as `table` does), not a subset of PIXER's keypoints."""
    import json

    from pixer_cv.cli import main

    out = tmp_path / "c.json"
    assert main(["vo", "sample", "--detector", "ORB", "--max-frames", "4", "--seeds", "1", "--quiet",
                 "--control", "spread:1", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["kp_mean"] == 2000.0  # the bare count of the sample's frames
    assert summary["control"] == "spread:1"
    from pixer_cv.eval.table import control_detector, default_make_detector
    from pixer_cv.overdetect import OverDetector

    det = control_detector(default_make_detector, "ORB")("ORB", True)
    assert isinstance(det, OverDetector) and det.factor == 1.5  # auto's pool, the plain ORB


def test_vo_old_pixer_flags_refused_and_ignored_flags_refused(capsys):
    for flag in ("--pixer", "--no-pixer"):
        with pytest.raises(SystemExit) as exc:
            main(["vo", "sample", flag, "--quiet"])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert f"{flag} was removed" in err and "--bare" in err and "--policy pixer" in err
    assert main(["vo", "sample", "--bare", "--policy", "spread:0.5", "--quiet"]) == 2
    assert "--bare runs the bare detector: --policy would be ignored; drop it or --bare" in capsys.readouterr().err
    assert main(["vo", "sample", "--bare", "--p-t", "0.1", "--control", "spread:1", "--quiet"]) == 2
    assert "--p-t, --control would be ignored; drop them or --bare" in capsys.readouterr().err


def test_vo_row_names():
    from argparse import Namespace

    from pixer_cv.cli.vo import _variant

    base = dict(control=None, bare=False, policy=None, p_t=None, sigma_t=None, weights=None)
    assert _variant(Namespace(**base)) == "default"
    assert _variant(Namespace(**{**base, "policy": "auto"})) == "default"
    assert _variant(Namespace(**{**base, "policy": "Pixer"})) == "pixer"
    assert _variant(Namespace(**{**base, "weights": "w.pt"})) == "pixer"
    assert _variant(Namespace(**{**base, "policy": "spread:0.5"})) == "policy spread:0.5"
    assert _variant(Namespace(**{**base, "sigma_t": 0.1})) == "thresholds"
    assert _variant(Namespace(**{**base, "bare": True})) == "bare"
    assert _variant(Namespace(**{**base, "control": "spread:1"})) == "control spread:1"
