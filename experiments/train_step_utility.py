"""Train a utility head on step labels weighted by translational parallax (issue #34 item 3).

    .venv/bin/python experiments/train_step_utility.py --out runs/step_utility/step1.pt

Labels (:mod:`pixer_cv.data.step_labels`): the over-detected candidates (pool 1.5, what the
count-preserving default chooses from) of ORB, SIFT, BRISK, FAST and GFTT on the *training*
sequences only — KITTI 06 and 01 (first 51 frames, step 1: the matching VO's step) and 7-Scenes
RedKitchen (step 5: the VO tables' indoor keyframe step, every 10th frame labelled). Target =
correct at the step × min(1, parallax / the frame's median). The shipped backbone, P and U are
frozen; only the head learns (no position table: it is used inside the 32-px grid, where
position says nothing). The last 20 % of each sequence's frames are held out; the step with the
best held-out label AUC is kept. Writes the weights with a card (``meta["utility_head"]``).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

TRAINING = (
    ("../shared/data/kitti_06_first51", 1, 1),
    ("../shared/data/kitti_01_first51", 1, 1),
    ("../shared/data/7scenes_redkitchen_1000", 5, 10),
)
"""(sequence, step, stride): training sequences only (never KITTI 00 or the desk)."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--cache", default="runs/step_labels")
    ap.add_argument("--detectors", default="ORB,SIFT,BRISK,FAST,GFTT")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--hidden", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", default="spread:keep=1,pool=1.5,rank=utility",
                    help="the policy written into the card (what `auto` means for these weights)")
    args = ap.parse_args(argv)
    import cv2
    import torch

    from pixer_cv import Pixer
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.data.step_labels import frames_with_targets, step_labels_cached
    from pixer_cv.runtime.weights import pretrained_path, read_weights, save_weights
    from pixer_cv.training.utility import (UtilityConfig, evaluate, prepare_frames, split_held_out,
                                           train_head)

    torch.set_num_threads(1)
    t0 = time.time()
    base_path, _ = pretrained_path("default")
    net = Pixer.load(base_path, backend="torch").net.eval()
    frames, data = [], []
    for seq_dir, step, stride in TRAINING:
        seq = load_sequence(seq_dir)
        labelled = []
        for det in args.detectors.split(","):
            if det == "BRISK" and not hasattr(cv2, "BRISK_create"):
                continue
            t1 = time.time()
            labelled += frames_with_targets(step_labels_cached(seq_dir, det, args.cache, step, stride=stride))
            print(f"labels {seq.name} {det}: {time.time() - t1:.0f} s", flush=True)
        frames += prepare_frames(net, seq, labelled, seq.name)
        data.append({"sequence": seq.name, "step": step, "stride": stride,
                     "labelled_frames": len({f.frame for f in labelled})})
    held_in, held_out = split_held_out(frames, 0.2)
    prep_s = time.time() - t0
    print(f"frames: {len(held_in)} held-in, {len(held_out)} held-out ({prep_s:.0f} s to prepare)", flush=True)
    cfg = UtilityConfig(steps=args.steps, hidden=args.hidden, seed=args.seed)
    record = train_head(net, held_in, cfg, progress=lambda s, l: print(f"step {s} loss {l:.4f}", flush=True),
                        select_on=held_out)
    head = net.utility_head
    ev_in, ev_out = evaluate(head, held_in), evaluate(head, held_out)
    print("held-in", ev_in, "held-out", ev_out, flush=True)
    payload = read_weights(base_path)
    meta = dict(payload.get("meta", {}))
    meta["utility_head"] = {
        "arch": cfg.arch(), "issue": 34, "backbone": "frozen (shipped lite_default P/U unchanged)",
        "data": data, "detectors": args.detectors.split(","), "pool": 1.5,
        "label": "ratio-test (0.8) match to frame i+step with GT Sampson < 1 px, times "
                 "min(1, translational parallax / the frame's median over correct matches)",
        "split": "last 20 % of each sequence's labelled frames held out",
        "steps": record["steps"], "selected_step": record["selected_step"], "batch_frames": cfg.batch,
        "lr": cfg.lr, "seed": cfg.seed, "train_wall_s": record["wall_s"], "prepare_wall_s": round(prep_s, 1),
        "pos_weight": record["pos_weight"], "held_in": ev_in, "held_out": ev_out,
        "selection_curve": record["selection_curve"], "policy": args.policy,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_weights(args.out, payload["preset"], net.state_dict(), meta)
    Path(args.out + ".json").write_text(json.dumps(meta["utility_head"], indent=1) + "\n")
    print(f"wrote {args.out} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
