"""``pixer-cv hpatches`` on a tiny HPatches-layout fixture (scikit-image's camera at 160 px, a
pure translation, a rotation and a projective warp; an illumination sequence under the
identity) — the whole command in seconds — and its refusals."""
from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from pixer_cv.cli import main
from pixer_cv.eval.controls import CONTROLS

SIZE = 160


def _rotation(deg, c=(SIZE - 1) / 2):
    a = np.deg2rad(deg)
    T = np.array([[1.0, 0, c], [0, 1, c], [0, 0, 1]])
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return T @ R @ np.linalg.inv(T)


HOMOGRAPHIES = {2: np.array([[1.0, 0, 6], [0, 1, -4], [0, 0, 1]]), 3: _rotation(8.0),
                4: np.array([[0.95, 0.05, 4.0], [-0.03, 1.02, 2.0], [2e-4, -1e-4, 1.0]])}


def _write_root(root, camera, names):
    img = cv2.resize(camera, (SIZE, SIZE), interpolation=cv2.INTER_AREA)
    for name in names:
        seq = root / name
        seq.mkdir(parents=True)
        cv2.imwrite(str(seq / "1.ppm"), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        for k, H in HOMOGRAPHIES.items():
            if name.startswith("v_"):
                out = cv2.warpPerspective(img, H, (SIZE, SIZE))
            else:  # illumination: the same view, darker and lower in contrast
                H = np.eye(3)
                out = np.clip(img.astype(np.float64) * (1.0 - 0.15 * k) + 10 * k, 0, 255).astype(np.uint8)
            cv2.imwrite(str(seq / f"{k}.ppm"), cv2.cvtColor(out, cv2.COLOR_GRAY2BGR))
            np.savetxt(seq / f"H_1_{k}", H)
    return root


@pytest.fixture
def hpatches_root(tmp_path, camera):
    return _write_root(tmp_path / "hpatches", camera, ("v_camera", "i_camera"))


@pytest.fixture
def viewpoint_root(tmp_path, camera):
    """A root of one kind: a single viewpoint sequence, no i_* at all."""
    return _write_root(tmp_path / "hpatches_v", camera, ("v_camera",))


POLICY = "spread:150,pool=1.5,rank=score"  # fewer than ORB finds at 160 px: the selections differ


def test_hpatches_cli_on_the_fixture(hpatches_root, tmp_path, capsys):
    out = tmp_path / "out"
    policy = POLICY
    rc = main(["hpatches", str(hpatches_root), "--detectors", "ORB", "--jobs", "1", "--quiet",
               "--policy", policy, "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "hpatches.json").read_text())
    assert data["meta"]["matchers"] == ["mnn", "ratio"] and data["meta"]["n_sequences"] == 2
    assert data["meta"]["policy"] == policy
    assert (data["meta"]["kinds_found"], data["meta"]["kinds_absent"]) == (["viewpoint", "illumination"], [])
    rows = data["rows"]
    assert [(r["sequence"], r["kind"], r["targets"]) for r in rows] == [
        ("i_camera", "illumination", [2, 3, 4]), ("v_camera", "viewpoint", [2, 3, 4])]
    # the policy as `default`, PIXER's learned choice beside it as `pixer` (the bare count)
    assert rows[0]["selections"] == ["bare", "default", "pixer", *CONTROLS]
    for r in rows:  # every selection but the bare detector and PIXER's keeps the policy's count, image by image
        for s in r["selections"][1:]:
            if s != "pixer":
                assert [p["keypoints"] for p in r["per_pair"][s]] == [[150, 150]] * 3
        assert [p["keypoints"] for p in r["per_pair"]["pixer"]] == [p["keypoints"] for p in r["per_pair"]["bare"]]
        assert min(p["keypoints"][0] for p in r["per_pair"]["bare"]) > 150
    mma = {s: data["summary"]["viewpoint"]["ORB"]["mnn"][s]["mma"]["3"] for s in rows[0]["selections"]}
    assert len(set(mma.values())) > 1  # different keypoints, different numbers
    translation = rows[1]["per_pair"]["bare"][0]["matchers"]["mnn"]
    assert translation["correct"][2] / translation["matches"] > 0.5  # real photo, known shift
    assert set(data["summary"]) == {"viewpoint", "illumination", "all"}
    assert set(data["summary"]["all"]) == {"ORB"}  # one detector: no pooled "all" repeating it
    assert set(data["vs_spread"]["all"]["ORB"]["ratio"]) == {"bare", "default", "pixer", *CONTROLS} - {"spread"}
    vs = data["vs_spread"]["all"]["ORB"]["mnn"]["default"]["mma"]
    assert vs["clusters"] == 2 and vs["interval"] is None  # 2 sequences: no bootstrap interval
    md = (out / "hpatches.md").read_text()
    assert "| viewpoint | ORB | mnn | spread |" in md and "| v_camera | ORB | ratio |" in md
    assert "| all | ORB | mnn | spread |" in md and "| all | all |" not in md
    # the sequence count, then the pair count, in every row; and in the JSON summaries
    assert "| viewpoint | ORB | mnn | spread | 1 | 3 |" in md and "| all | ORB | ratio | bare | 2 | 6 |" in md
    assert data["summary"]["all"]["ORB"]["mnn"]["bare"]["sequences"] == 2
    # the corner-error AUC at 1/3/5 px per selection, per kind and pooled, from the pairs' corner errors
    from pixer_cv.eval.hpatches_stats import corner_auc

    for group in ("viewpoint", "illumination", "all"):
        for m in ("mnn", "ratio"):
            for sel in rows[0]["selections"]:
                errs = [p["matchers"][m]["corner_error"] for r in rows if group in ("all", r["kind"])
                        for p in r["per_pair"][sel]]
                auc = data["summary"][group]["ORB"][m][sel]["homography_auc"]
                assert auc == corner_auc([float("inf") if e is None else e for e in errs])
    assert data["summary"]["illumination"]["ORB"]["mnn"]["bare"]["homography_auc"]["5"] > 0.5  # identity: easy
    assert "| AUC@1 | AUC@3 | AUC@5 |" in md
    assert data["vs_spread"]["illumination"]["ORB"]["mnn"]["pixer"]["homography"]["sequences"] == 1
    assert (out / "mma_ORB.png").stat().st_size > 0 and not (out / "mma_all.png").exists()
    assert md in capsys.readouterr().out


def test_hpatches_cli_on_a_root_of_one_kind(viewpoint_root, tmp_path, capsys):
    """A root holding only v_* under the default --sequences v_,i_ runs (it used to be refused),
    and the JSON and the report say which kinds were found and which requested kind was absent."""
    out = tmp_path / "out_v"
    rc = main(["hpatches", str(viewpoint_root), "--detectors", "ORB", "--jobs", "1", "--quiet",
               "--policy", POLICY, "--matcher", "mnn", "--max-pairs", "2", "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "hpatches.json").read_text())
    meta = data["meta"]
    assert meta["sequences"] == "v_,i_" and meta["n_sequences"] == 1
    assert (meta["kinds_found"], meta["kinds_absent"], meta["prefixes_absent"]) == (["viewpoint"], ["illumination"], ["i_"])
    assert [(r["sequence"], r["targets"]) for r in data["rows"]] == [("v_camera", [2, 3])]
    md = (out / "hpatches.md").read_text()
    assert ("sequences v_,i_ (1 found; kinds found: viewpoint; requested but absent: illumination; "
            "no sequence starts with 'i_'), ") in md
    # one kind: the "all" group would repeat "viewpoint" row for row — left out, JSON and report
    assert list(data["summary"]) == ["viewpoint"] == list(data["vs_spread"])
    assert "| viewpoint | ORB | mnn | default |" in md and "| all |" not in md
    # one sequence: the differences vs spread have no interval, in the JSON and the report
    vs = data["vs_spread"]["viewpoint"]["ORB"]["mnn"]["default"]
    assert all(vs[q]["interval"] is None and vs[q]["clusters"] == 1 for q in ("mma", "homography", "repeatability"))
    row = next(line for line in md.splitlines() if line.startswith("| viewpoint | ORB | mnn | default |"))
    assert row.endswith(" [n/a (1 sequence)] |") and row.count("[n/a (1 sequence)]") == 3
    assert row.startswith("| viewpoint | ORB | mnn | default | 1 | 2 |")
    assert md in capsys.readouterr().out
    # none of the requested prefixes: a one-line refusal naming the prefixes the root has
    assert main(["hpatches", str(viewpoint_root), "--out", str(out / "x"), "--sequences", "i_"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("no sequence starts with 'i_'; the root has v_ (1) (see --sequences)") and "\n" not in err
    assert not (out / "x").exists()


def test_hpatches_cli_refusals(hpatches_root, tmp_path, capsys):
    out = tmp_path / "x"
    base = ["hpatches", str(hpatches_root), "--out", str(out), "--detectors", "ORB", "--quiet"]
    cases = [
        (["hpatches", str(tmp_path / "missing"), "--out", str(out)], "HPatches root not found"),
        (base + ["--sequences", "v_,q_"], "unknown sequence prefix 'q_'"),
        (base + ["--sequences", "v_zzz"], "no sequence starts with 'v_zzz'; the root has v_ (1), i_ (1)"),
        (base + ["--matcher", "mnn,knn"], "unknown matcher 'knn'"),
        (base + ["--policy", "area-keep:0.7"], "image areas"),
        (base + ["--detectors", "NOPE"], "unknown feature type"),
        (base + ["--max-pairs", "-1"], "max_pairs must be >= 0"),
        (base + ["--jobs", "0"], "--jobs must be >= 1"),
        (base + ["--weights", str(tmp_path / "w.pt")], "weight file not found"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    (hpatches_root / "v_camera" / "H_1_3").unlink()
    assert main(base) == 2
    assert capsys.readouterr().err.strip().endswith("v_camera: missing H_1_3")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["hpatches", str(empty), "--out", str(out)]) == 2
    assert "no HPatches sequence folder" in capsys.readouterr().err
    assert not out.exists()


def test_evaluation_doc_lists_the_rows_and_every_control():
    """docs/evaluation.md's HPatches section names the rows as they are (bare, default, pixer) and
    every control the command measures (pixer_cv.eval.controls.CONTROLS, ssc and quadtree too)."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "evaluation.md").read_text()
    section = doc[doc.index("## HPatches"):]
    section = section[: section.index("\n## ", 1)]
    assert "The rows:" in section and "Images are read as greyscale" in section
    rows = section[section.index("The rows:"): section.index("Images are read as greyscale")]
    named = re.findall(r"^- `([a-z-]+)` —", rows, flags=re.MULTILINE)
    assert named == ["bare", "default", "pixer"]
    controls = rows[rows.index("`pixer_cv.eval.controls.CONTROLS`"):]
    assert re.findall(r"`([a-z-]+)` \(", controls) == list(CONTROLS)
    assert "`pixer` (`--policy`" not in section  # the old label of the policy row
