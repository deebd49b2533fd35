"""``pixer-cv maps``: P, U and F for every image of a folder (batched, DataLoader-fed).

Stopping and continuing (issue #47): every map file is written atomically, an image counts as
done when its three files exist, and the settings are kept in ``OUT/.pixer-maps.json``; the
same command started again (same weights, backend and policy) continues with the images not
done yet. Ctrl-C or SIGTERM stops it with exit 130 and one line saying how many images are done.
"""
from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import threading
from pathlib import Path
from typing import Any, Dict, Optional


def register(sub) -> None:
    p = sub.add_parser("maps", help="write P/U/F maps for a folder of images")
    p.add_argument("folder", help="image folder")
    p.add_argument("--out", required=True, help="output folder (NAME_P.png, NAME_U.png: uint16 = value·65535; "
                                                "NAME_F.png: uint8 255 keep); a stopped run continues "
                                                "when started again with the same settings")
    p.add_argument("--weights", default=None, help="weight file (.pt or .onnx; default: shipped)")
    p.add_argument("--backend", default="auto", help="auto, torch, onnxruntime, cv2.dnn")
    p.add_argument("--policy", default=MAPS_POLICY,
                   help="area rule for F: area-keep:KEEP,by (default %(default)s: the half of the "
                        "image with the highest S = P(1-U)) or fixed:p_t,sigma_t (the paper's)")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--workers", type=int, default=0, help="DataLoader decoding processes")
    p.add_argument("--shard", default="0/1", help="i/n: this machine takes every n-th file from i")
    p.add_argument("--recursive", action="store_true")
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing output files (default: continue a run with the same settings, "
                        "refuse others)")
    p.set_defaults(func=run)


MAPS_POLICY = "area-keep:0.5,score"
"""F written by ``pixer-cv maps`` by default. A keypoint rule (``spread``, the default of
``wrap``) chooses among keypoints and has no area, so its F would keep every pixel; ``maps``
takes area rules only."""

SETTINGS_FILE = ".pixer-maps.json"
"""Beside the maps: the settings they were written with (a rerun with the same continues)."""


def _shard(text: str) -> tuple:
    i, sep, n = text.partition("/")
    if not sep or not i.strip().isdigit() or not n.strip().isdigit():
        raise ValueError(f"--shard must look like 0/4, got {text!r}")
    return int(i), int(n)


def _settings(args: argparse.Namespace) -> Dict[str, Any]:
    weights = None if args.weights is None else str(Path(args.weights).resolve())
    return {"weights": weights, "backend": args.backend, "policy": args.policy.strip().lower()}


def _written_with(out: Path) -> Optional[Dict[str, Any]]:
    try:
        return json.loads((out / SETTINGS_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


WORKERS_STOPPED = re.compile(r"DataLoader worker .* is killed by signal: (Terminated|Interrupt|Hangup)")
"""torch's error when a stop signal (SIGTERM to the process group) ended a decoding worker."""


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from ..eval.executor import Interrupted, TaskFailed, mark_stopping
    from ..eval.report import write_bytes_atomic, write_text_atomic
    from ..policies import apply_policy, parse_policy
    from ..runtime.folder import ImageFiles, iter_featureness
    from ..runtime.pixer import Pixer

    shard = _shard(args.shard)
    policy = parse_policy(args.policy)
    if not policy.makes_mask():
        raise ValueError(f"--policy {args.policy!r} is a keypoint rule: it selects keypoints and has "
                         f"no area to write as F; give an area rule (area-keep:..., fixed:...), "
                         f"default {MAPS_POLICY}")
    files = ImageFiles(args.folder, recursive=args.recursive, shard=shard)  # validates early
    out = Path(args.out)
    root = Path(args.folder)

    def targets(path: Any):
        rel = Path(path).relative_to(root).with_suffix("")
        return [out / f"{rel}_{tag}.png" for tag in ("P", "U", "F")]

    settings = _settings(args)
    done = set()
    if not args.overwrite:
        clash = [t for f in files.files for t in targets(f) if t.exists()]
        if clash:
            before = _written_with(out)
            if before != settings:
                what = "by other settings" if before is not None else "by another run"
                raise FileExistsError(f"{len(clash)} output file(s) exist, written {what}, e.g. {clash[0]}; "
                                      f"pass --overwrite")
            done = {f for f in files.files if all(t.exists() for t in targets(f))}
            print(f"pixer-cv maps: continuing: {len(done)} of {len(files)} image(s) already have their "
                  "maps", file=sys.stderr)
    pixer = Pixer.load(args.weights, backend=args.backend)
    write_text_atomic(out / SETTINGS_FILE, json.dumps(settings, indent=1) + "\n")
    n = 0

    def kept() -> Dict[str, Any]:
        return {"done": dict.fromkeys(range(len(done) + n)), "total": len(files), "partial": str(out),
                "unit": "images", "note": "the same command continues"}

    frames = iter_featureness(pixer, root, batch_size=args.batch_size, num_workers=args.workers,
                              recursive=args.recursive, shard=shard, skip=done.__contains__)
    children = None
    stop: Optional[Exception] = None
    try:
        for path, feat in frames:
            if children is None and args.workers > 0 and threading.current_thread() is threading.main_thread():
                # torch's SIGCHLD handler (set up with the first batch) raises wherever this
                # process is when a decoding worker dies, even while it shuts the workers down
                # after a stop; without it a dead worker is still found (by the DataLoader's own
                # check), as an error here
                children = signal.signal(signal.SIGCHLD, signal.SIG_DFL)
            feat = apply_policy(policy, feat)
            # F last: an image is done when all three exist, each written whole
            for target, img in zip(targets(path), (np.round(feat.prob * 65535).astype(np.uint16),
                                                   np.round(feat.uncertainty * 65535).astype(np.uint16),
                                                   feat.mask)):
                ok, png = cv2.imencode(".png", img)
                if not ok:
                    raise ValueError(f"could not encode {target}")
                write_bytes_atomic(target, png.tobytes())
            n += 1
    except KeyboardInterrupt:
        stop = Interrupted(**kept())
    except RuntimeError as exc:
        if WORKERS_STOPPED.search(str(exc)):  # SIGTERM to the group reached the workers first
            mark_stopping()
            stop = Interrupted(**kept())
        elif "DataLoader worker" in str(exc):
            stop = TaskFailed(failures=[("decoding", exc)], **kept())
        else:
            raise
    finally:
        frames.close()  # ends the DataLoader's workers now
        if children is not None:
            signal.signal(signal.SIGCHLD, children)
    if stop is not None:
        raise stop from None
    print(f"wrote P/U/F maps of {n} image(s) to {out} ({pixer!r}, policy {args.policy})", file=sys.stderr)
    return 0
