from __future__ import annotations

import json

from pixer_cv.cli import main
from pixer_cv.eval.match_quality import RANKED_QUANTITIES, SELECTIONS


def test_match_quality_on_the_bundled_sample(tmp_path, capsys):
    out = tmp_path / "mq"
    rc = main(["match-quality", "sample", "--min-baseline", "0.5", "--stride", "6",
               "--detectors", "ORB", "--policy", "spread:800,pool=1", "--jobs", "1", "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "match_quality.json").read_text())
    assert data["meta"]["policy"] == "spread:800,pool=1" and data["meta"]["min_baseline"] == 0.5
    res = data["results"]["ORB"]
    assert set(SELECTIONS) <= set(res) and set(res["by_rank"]) == set(RANKED_QUANTITIES)
    assert res["all"]["pairs"] >= 5
    assert res["all"]["precision"] > 0.5  # real KITTI frames, true geometry
    for name in SELECTIONS[1:]:
        assert abs(res[name]["kp_per_frame"] - 800) <= 1
    md = (out / "match_quality.md").read_text()
    assert "| ORB | pixer |" in md and "| ORB | response |" in md
    assert "Precision of all ratio-test matches" in capsys.readouterr().out


def test_match_quality_bad_input(tmp_path, capsys):
    base = ["match-quality", "sample", "--min-baseline", "0.5", "--out", str(tmp_path / "x")]
    assert main(base + ["--policy", "area-keep:0.7"]) == 2
    assert "image areas" in capsys.readouterr().err
    assert main(base + ["--detectors", "NOPE"]) == 2
    assert "unknown feature type" in capsys.readouterr().err
    assert main(base + ["--keep", "1.5"]) == 2
    assert main(["match-quality", str(tmp_path / "missing"), "--min-baseline", "1", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
