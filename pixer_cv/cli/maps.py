"""``pixer-cv maps``: P, U and F for every image of a folder (batched, DataLoader-fed)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("maps", help="write P/U/F maps for a folder of images")
    p.add_argument("folder", help="image folder")
    p.add_argument("--out", required=True, help="output folder (NAME_P.png, NAME_U.png: uint16 = value·65535; "
                                                "NAME_F.png: uint8 255 keep)")
    p.add_argument("--weights", default=None, help="weight file (.pt or .onnx; default: shipped)")
    p.add_argument("--backend", default="auto", help="auto, torch, onnxruntime, cv2.dnn")
    p.add_argument("--policy", default=MAPS_POLICY,
                   help="area rule for F: area-keep:KEEP,by (default %(default)s: the half of the "
                        "image with the highest S = P(1-U)) or fixed:p_t,sigma_t (the paper's)")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--workers", type=int, default=0, help="DataLoader decoding processes")
    p.add_argument("--shard", default="0/1", help="i/n: this machine takes every n-th file from i")
    p.add_argument("--recursive", action="store_true")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")
    p.set_defaults(func=run)


MAPS_POLICY = "area-keep:0.5,score"
"""F written by ``pixer-cv maps`` by default. A keypoint rule (``spread``, the default of
``wrap``) chooses among keypoints and has no area, so its F would keep every pixel; ``maps``
takes area rules only."""


def _shard(text: str) -> tuple:
    i, sep, n = text.partition("/")
    if not sep or not i.strip().isdigit() or not n.strip().isdigit():
        raise ValueError(f"--shard must look like 0/4, got {text!r}")
    return int(i), int(n)


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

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

    def targets(path: str):
        rel = Path(path).relative_to(root).with_suffix("")
        return [out / f"{rel}_{tag}.png" for tag in ("P", "U", "F")]

    if not args.overwrite:
        clash = [t for f in files.files for t in targets(str(f)) if t.exists()]
        if clash:
            raise FileExistsError(f"{len(clash)} output file(s) exist, e.g. {clash[0]}; pass --overwrite")
    pixer = Pixer.load(args.weights, backend=args.backend)
    n = 0
    for path, feat in iter_featureness(pixer, root, batch_size=args.batch_size, num_workers=args.workers,
                                       recursive=args.recursive, shard=shard):
        feat = apply_policy(policy, feat)
        p_png, u_png, f_png = targets(path)
        p_png.parent.mkdir(parents=True, exist_ok=True)
        for target, img in ((p_png, np.round(feat.prob * 65535).astype(np.uint16)),
                            (u_png, np.round(feat.uncertainty * 65535).astype(np.uint16)),
                            (f_png, feat.mask)):
            if not cv2.imwrite(str(target), img):
                raise ValueError(f"could not write {target}")
        n += 1
    print(f"wrote P/U/F maps of {n} image(s) to {out} ({pixer!r}, policy {args.policy})", file=sys.stderr)
    return 0
