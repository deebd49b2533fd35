"""Train the utility head (issue #27) on the training sequences' utility labels.

    .venv/bin/python experiments/train_utility_head.py --out runs/utility/lite_utility.pt

Labels: ``experiments/utility_labels_build.py`` (cached; computed here when missing). The
backbone, P and U heads of the shipped weights are frozen; the last 20 % of each sequence's
frames are held out for the label AUC. Writes the weight file (shipped P/U + the head) with a
model card entry in its meta, and ``<out>.json`` (the same record).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--cache", default="runs/labels")
    ap.add_argument("--detectors", default="ORB,SIFT,BRISK,FAST,GFTT")
    ap.add_argument("--pool", type=float, default=1.5)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--hidden", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-position", action="store_true", help="(ablation) zero the coordinates")
    args = ap.parse_args(argv)
    import cv2
    import numpy as np
    import torch

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from utility_labels_build import TRAINING

    from pixer_cv import Pixer
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.data.utility_labels import LabelConfig, labels_cached
    from pixer_cv.runtime.weights import pretrained_path, read_weights, save_weights
    from pixer_cv.training.utility import (UtilityConfig, evaluate, prepare_frames, split_held_out,
                                           train_head)

    torch.set_num_threads(1)
    t0 = time.time()
    base_path, _ = pretrained_path("default")
    net = Pixer.load(base_path, backend="torch").net.eval()
    frames, data = [], []
    for seq_dir, baselines, stride in TRAINING:
        seq = load_sequence(seq_dir)
        labelled = []
        for det in args.detectors.split(","):
            if det == "BRISK" and not hasattr(cv2, "BRISK_create"):
                continue
            labelled += labels_cached(seq_dir, det, args.cache,
                                      LabelConfig(min_baselines=baselines, stride=stride), pool=args.pool)
        frames += prepare_frames(net, seq, labelled, seq.name)
        data.append({"sequence": seq.name, "min_baselines": list(baselines), "stride": stride,
                     "labelled_frames": len({f.frame for f in labelled})})
    held_in, held_out = split_held_out(frames, 0.2)
    prep_s = time.time() - t0
    print(f"frames: {len(held_in)} held-in, {len(held_out)} held-out ({prep_s:.0f} s to prepare)", flush=True)
    cfg = UtilityConfig(steps=args.steps, hidden=args.hidden, seed=args.seed)
    record = train_head(net, held_in, cfg, progress=lambda s, l: print(f"step {s} loss {l:.4f}", flush=True))
    head = net.utility_head
    ev_in, ev_out = evaluate(head, held_in), evaluate(head, held_out)
    per_group = {g: evaluate(head, [f for f in held_out if f.group == g])
                 for g in sorted({f.group for f in held_out})}
    print("held-in", ev_in, "held-out", ev_out, flush=True)
    for g, e in per_group.items():
        print(f"  held-out {g}: {e}", flush=True)
    payload = read_weights(base_path)
    meta = dict(payload.get("meta", {}))
    meta["utility_head"] = {
        "arch": cfg.arch(), "issue": 27, "backbone": "frozen (shipped lite_default P/U unchanged)",
        "data": data, "detectors": args.detectors.split(","), "pool": args.pool,
        "label": "1 = ratio-test (0.8) match to the partner frame(s) has GT Sampson < 1 px; mean over offsets",
        "split": "last 20 % of each sequence's labelled frames held out",
        "steps": record["steps"], "batch_frames": cfg.batch, "lr": cfg.lr, "seed": cfg.seed,
        "train_wall_s": record["wall_s"], "prepare_wall_s": round(prep_s, 1),
        "pos_weight": record["pos_weight"], "last_loss": record["last_loss"],
        "loss_curve": record["loss_curve"][:: max(1, len(record["loss_curve"]) // 10)],
        "held_in": ev_in, "held_out": ev_out, "held_out_by_sequence": per_group,
    }
    save_weights(args.out, payload["preset"], net.state_dict(), meta)
    Path(args.out + ".json").write_text(json.dumps(meta["utility_head"], indent=1) + "\n")
    print(f"wrote {args.out} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
