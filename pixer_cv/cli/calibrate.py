"""``pixer-cv calibrate``: learn this rig's keypoint utility from its own footage (no poses).

Labels the chosen detector's over-detected candidates by RANSAC-inlier consistency across a
few frame offsets (chosen from the footage's motion), trains the utility head on them (backbone,
P and U frozen) and writes weights with a model card. Use them with
``pixer_cv.wrap(det, weights=OUT)`` or ``--weights OUT``; ``pixer-cv export --weights OUT``
exports them. Interrupted runs resume when started again with the same arguments.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Tuple


def _frames(text: Optional[str]) -> Optional[Tuple[int, int]]:
    if text is None:
        return None
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return int(start or 0), int(stop) if stop else 1 << 62
    except ValueError:
        raise ValueError(f"--frames must be START:STOP (frame indices, STOP exclusive), got {text!r}") from None


def _offsets(text: Optional[str]) -> Optional[Tuple[int, ...]]:
    if text is None:
        return None
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--offsets must be comma-separated frame gaps, got {text!r}") from None


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="learn this rig's keypoint utility from its own footage",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("footage", help="a folder of images, a sequence folder (images/ + calib.txt) or a video")
    p.add_argument("--out", required=True, help="weight file to write (.pt)")
    p.add_argument("--detector", default="ORB",
                   help="feature type(s) whose keypoints are labelled, comma-separated (default ORB)")
    p.add_argument("--minutes", type=float, default=None,
                   help="training time cap in minutes (default: CalibrateConfig's, 5)")
    p.add_argument("--steps", type=int, default=1500, help="training steps (default 1500)")
    p.add_argument("--frames", default=None, help="START:STOP frames to use (default all)")
    p.add_argument("--stride", type=int, default=1, help="read every N-th frame")
    p.add_argument("--max-labelled-frames", type=int, default=300,
                   help="label at most this many frames (evenly spaced)")
    p.add_argument("--offsets", default=None,
                   help="label offsets in frames, e.g. 2,6 (default: chosen from the motion)")
    p.add_argument("--step", type=int, default=None,
                   help="label at the client's frame step (the VO's: 1, or its keyframe step) instead "
                        "of offsets chosen from the motion, with positives weighted by translational "
                        "parallax (issue #35)")
    p.add_argument("--max-gap", type=int, default=None,
                   help="the largest frame gap tried when choosing offsets (default 30)")
    p.add_argument("--fx", type=float, default=None,
                   help="focal length (px) when there is no calib.txt; without either, a "
                        "fundamental matrix is fitted (no intrinsics needed)")
    p.add_argument("--fy", type=float, default=None)
    p.add_argument("--cx", type=float, default=None, help="principal point (default: image centre)")
    p.add_argument("--cy", type=float, default=None)
    p.add_argument("--weights", default=None, help="P/U weights to keep (default: shipped)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import features
    from ..data.footage import intrinsics_matrix, open_footage
    from ..data.ransac_labels import RansacLabelConfig
    from ..training.calibrate import CalibrateConfig, calibrate

    dets = tuple(d.strip().upper() for d in args.detector.split(",") if d.strip())
    unknown = [d for d in dets if d not in features.available()]
    if unknown or not dets:
        raise ValueError(f"unknown feature type(s) {unknown or dets}; available: {', '.join(features.available())}")
    if args.step is not None and args.offsets is not None:
        raise ValueError("give --step or --offsets, not both")
    if args.step is not None and args.step < 1:
        raise ValueError(f"--step must be >= 1, got {args.step}")
    label_args = {"offsets": _offsets(args.offsets)}
    if args.step is not None:
        label_args.update(offsets=(int(args.step),), parallax=True)
    if args.max_gap is not None:
        label_args["max_gap"] = args.max_gap
    timing = {} if args.minutes is None else {"minutes": args.minutes}
    config = CalibrateConfig(detectors=dets, steps=args.steps, seed=args.seed,
                             max_labelled_frames=args.max_labelled_frames,
                             labels=RansacLabelConfig(**label_args), **timing)
    footage = open_footage(args.footage, frames=_frames(args.frames), stride=args.stride)
    if args.fx is not None:
        footage.K = intrinsics_matrix(args.fx, args.fy, args.cx, args.cy, footage.image(0).shape[:2])
        footage.intrinsics_from = "given"
    elif any(v is not None for v in (args.fy, args.cx, args.cy)):
        raise ValueError("--fy/--cx/--cy need --fx")
    from tqdm import tqdm

    bars = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            for b in bars.values():
                b.close()
            bar = bars[stage] = tqdm(total=total, desc=f"calibrate {stage.lower()}", file=sys.stderr,
                                     disable=args.quiet, leave=False, dynamic_ncols=True)
        bar.update(done - bar.n)

    log = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        calibrate(footage, args.out, config, base_weights=args.weights, log=log, progress=progress)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: one line of what is kept
        for b in bars.values():
            b.close()
        bars.clear()
        kept = getattr(exc, "kept", None) or f"what had finished in {args.out}.calib"
        print(f"pixer-cv calibrate: interrupted: kept {kept}; run the same command again to resume",
              file=sys.stderr)
        return 130
    finally:
        for b in bars.values():
            b.close()
    print(args.out)
    return 0
