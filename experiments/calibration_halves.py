"""Calibrate on the first half of a sequence, evaluate on the second (issue #28, item 3).

    .venv/bin/python experiments/calibration_halves.py [kitti] [desk] [--out results/calibration]

Per sequence:

1. ``pixer-cv calibrate`` on the first half (``--frames``; images and ``calib.txt`` only — the
   command never opens ``poses.txt``), labels of ORB, SIFT, BRISK, FAST and GFTT candidates;
2. the controls fitted on the **same** first-half labels (RANSAC, no poses): a 16 × 8
   ``position-prior`` table (``match-quality --position-prior``) and *position-only* weights —
   a utility head whose map is that table alone (bilinear), so the VO table can run the
   position control through exactly the calibrated model's selection code;
3. on the second half (a folder of links to its images with its GT poses, for measuring):
   ``pixer-cv match-quality`` with the calibrated weights (``auto`` = their utility veto;
   ``spread`` and ``position-prior`` columns from the same candidates), with the shipped
   weights (the uncalibrated default) and with the position-only weights; then
   ``pixer-cv table`` (matching front-end, 5 seeds, USAC) for the same three models.

Results go to ``<out>/<seq>/``; ``<out>/README.md`` is written from them by
``experiments/calibration_report.py``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = os.environ.get("PY", str(ROOT / ".venv/bin/python"))
DETECTORS = "ORB,SIFT,BRISK,FAST,GFTT"

SEQUENCES = {
    # name: (folder, first half, second half, match-quality min baseline, stride, VO frame step)
    "kitti": ("../shared/data/kitti_00_first200", (0, 100), (100, 200), 0.5, 1, 1),
    "desk": ("../shared/data/vamr_checkerboard_desk", (0, 368), (368, 736), 0.02, 2, 5),
}


def sh(cmd, log: Path) -> None:
    t0 = time.time()
    print("$", " ".join(str(c) for c in cmd), flush=True)
    with open(log, "a") as f:
        f.write("$ " + " ".join(str(c) for c in cmd) + "\n")
        f.flush()
        subprocess.run([str(c) for c in cmd], check=True, stdout=f, stderr=subprocess.STDOUT,
                       cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"})
        f.write(f"# {time.time() - t0:.0f} s\n")
    print(f"  {time.time() - t0:.0f} s", flush=True)


def second_half(src: Path, frames, dst: Path) -> Path:
    """A pixer-layout folder of links to ``src``'s frames ``frames`` with their poses (GT, for
    measuring only), calib and timestamps."""
    if (dst / "poses.txt").is_file():
        return dst
    (dst / "images").mkdir(parents=True, exist_ok=True)
    images = sorted((src / "images").iterdir())
    a, b = frames
    for k, img in enumerate(images[a:b]):
        link = dst / "images" / f"{k:06d}{img.suffix}"
        if not link.exists():
            link.symlink_to(img.resolve())
    for name in ("poses.txt", "timestamps.txt"):
        if (src / name).is_file():
            lines = (src / name).read_text().splitlines()
            (dst / name).write_text("\n".join(lines[a:b]) + "\n")
    (dst / "calib.txt").write_text((src / "calib.txt").read_text())
    return dst


def position_controls(weights: Path, out_dir: Path) -> tuple:
    """The position-prior JSON and the position-only weights, from the calibration's own labels."""
    import numpy as np
    import torch

    from pixer_cv.data.utility_labels import load_labels
    from pixer_cv.eval.position_prior import PositionPrior
    from pixer_cv.runtime.weights import read_weights, save_weights

    prior_path, pos_weights = out_dir / "position_prior.json", out_dir / "position_only.pt"
    if prior_path.is_file() and pos_weights.is_file():
        return prior_path, pos_weights
    payload = read_weights(weights)
    card = payload["meta"]["utility_head"]
    work = Path(str(weights) + ".calib")
    frames = []
    files = [info.get("file") for info in card["labels"].values()]
    paths = [work / f for f in files] if all(files) else sorted(work.glob("labels_*.npz"))
    for f in paths:
        frames += load_labels(f)[0]
    rows, cols = card["arch"]["grid_rows"], card["arch"]["grid_cols"]
    # the calibration's held-in split only (what its head trained on)
    from pixer_cv.training.calibrate import split_labels

    held_in, _ = split_labels(frames, 0.2)
    tables = [PositionPrior.fit(held_in, bins=(cols, rows), column=c) for c in range(frames[0].labels.shape[1])]
    table = np.mean([t.table for t in tables], axis=0)
    PositionPrior(table).save(prior_path)
    state = dict(payload["state_dict"])
    for k in list(state):
        if k.startswith("utility_head.") and not k.startswith("utility_head.position"):
            state[k] = torch.zeros_like(state[k])  # the content part says nothing
    p = np.clip(table, 1e-4, 1 - 1e-4)
    state["utility_head.position.table"] = torch.from_numpy(np.log(p / (1 - p))).float()
    meta = dict(payload["meta"])
    meta["utility_head"] = {**card, "kind": "position-only control (table fit on the calibration's held-in labels)"}
    save_weights(pos_weights, payload["preset"], state, meta)
    return prior_path, pos_weights


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequences", nargs="*", default=list(SEQUENCES))
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--skip-table", action="store_true")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    for name in args.sequences:
        folder, first, second, baseline, stride, step = SEQUENCES[name]
        out = ROOT / args.out / name
        out.mkdir(parents=True, exist_ok=True)
        log = out / "log.txt"
        weights = ROOT / "runs/calib" / f"{name}_first_half.pt"
        if not weights.is_file():
            sh([PY, "-m", "pixer_cv", "calibrate", folder, "--frames", f"{first[0]}:{first[1]}",
                "--detector", DETECTORS, "--out", weights, "--quiet"], log)
        card = json.loads(Path(str(weights) + ".json").read_text())
        (out / "model_card.json").write_text(json.dumps(card, indent=1) + "\n")
        prior, pos_only = position_controls(weights, out)
        half = second_half(ROOT / folder, second, ROOT / "runs/calib" / f"{name}_second_half")
        models = {"calibrated": weights, "uncalibrated": None, "position_only": pos_only}
        for label, w in models.items():
            mq = out / f"match_quality_{label}"
            if not (mq / "match_quality.json").is_file():
                cmd = [PY, "-m", "pixer_cv", "match-quality", half, "--out", mq, "--min-baseline", baseline,
                       "--stride", stride, "--policy", "auto", "--jobs", 2]
                if w is not None:
                    cmd += ["--weights", w]
                if label == "calibrated":
                    cmd += ["--position-prior", prior]
                sh(cmd, log)
        if args.skip_table:
            continue
        for label, w in models.items():
            tab = out / f"table_{label}"
            if not (tab / "table.csv").is_file():
                cmd = [PY, "-m", "pixer_cv", "table", half, "--detectors", DETECTORS, "--frame-step", step,
                       "--seeds", args.seeds, "--jobs", 2, "--quiet", "--estimator", "usac",
                       "--variants", "baseline,pixer,spread" if label == "calibrated" else "baseline,pixer",
                       "--out", tab]
                if w is not None:
                    cmd += ["--weights", w]
                sh(cmd, log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
