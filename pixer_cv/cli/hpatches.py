"""``pixer-cv hpatches``: the HPatches detector benchmark for equal-count keypoint selections
(issue #43).

For every pair 1 -> k of each sequence (ROOT/<seq>/1.ppm..6.ppm or .png, H_1_2..H_1_6) and each
detector, every selection from the same over-detected candidates at the same count — the bare
detector, the policy (`default`: `auto`, wrap()'s default), PIXER's learned choice (`pixer`) and the
controls of pixer_cv.eval.controls.CONTROLS (`random`, `response`, `spread`, ...) — is scored: MMA
at 1..10 px, homography accuracy and corner-error AUC at 1/3/5 px (RANSAC, mean corner error;
images at full resolution), matches, keypoints and repeatability; viewpoint (v_*) and illumination
(i_*) sequences apart and together (on the kinds present), per sequence and pooled, with paired
differences vs `spread` (cluster bootstrap over sequences, with at least 3).
Writes hpatches.json, hpatches.md and mma_<DETECTOR>.png.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

from ..features import HANDCRAFTED as DETECTORS


def register(sub) -> None:
    p = sub.add_parser("hpatches", help="HPatches MMA / homography / repeatability of equal-count selections",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("root", help="the HPatches sequences folder (hpatches-sequences-release)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--policy", default="auto",
                   help="the keypoint-level selection measured as `default` (auto: wrap()'s default); "
                        "PIXER's learned choice is measured beside it as `pixer`")
    p.add_argument("--weights", default=None, help="PIXER's weight file (.pt or .onnx; default: shipped)")
    p.add_argument("--sequences", default="v_,i_",
                   help="comma-separated name prefixes (v_, i_, or longer: v_boat)")
    p.add_argument("--max-pairs", type=int, default=0, help="the first N pairs 1->k of each sequence (0 = all)")
    p.add_argument("--matcher", default="mnn,ratio",
                   help="comma-separated: mnn (mutual nearest neighbours), ratio (Lowe's test at 0.8)")
    p.add_argument("--eps", type=float, default=3.0, help="repeatability distance (px)")
    p.add_argument("--jobs", type=int, default=2, help="sequence x detector tasks in parallel processes")
    p.add_argument("--executor", default="local",
                   help="local (a process pool, default) or ray[:ADDRESS] (pip install 'pixer_cv[cluster]')")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _task(seq_dir: str, det: str, policy: str, weights: Optional[str], config: Dict[str, Any]) -> Dict[str, Any]:
    from .. import features
    from ..eval.hpatches import HPatchesConfig, evaluate_sequence, read_sequence
    from .selections import policy_choices

    res = evaluate_sequence(read_sequence(seq_dir), features.create(det), policy_choices(policy, weights),
                            HPatchesConfig(**config))
    return {"detector": det, "path": seq_dir, **res}


def _check(args: argparse.Namespace, dets: List[str]) -> List[Any]:
    """Every flag and the layout checked before any work; the sequences to run."""
    from .. import features
    from ..eval.executor import parse_executor
    from ..eval.hpatches import HPatchesConfig, parse_prefixes, read_root
    from ..policies import resolve_policy
    from .pose_quality import describes

    unknown = [d for d in dets if d.upper() not in features.available()]
    if unknown or not dets:
        raise ValueError(f"unknown feature type(s) {unknown or dets}; available: {', '.join(features.available())}")
    blind = [d for d in dets if not describes(features.create(d))]
    if blind:
        raise ValueError(f"{', '.join(blind)}: no descriptor, and hpatches matches descriptors")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    parse_executor(args.executor)
    HPatchesConfig(matchers=tuple(args.matcher.split(",")), max_pairs=args.max_pairs, eps=args.eps)
    if args.weights is not None and not Path(args.weights).is_file():
        raise FileNotFoundError(f"weight file not found: {args.weights}")
    if not resolve_policy(policy=args.policy).selects():
        raise ValueError(f"--policy {args.policy!r} works on image areas; give a keypoint-level policy "
                         "(spread:..., auto, pixer)")
    return read_root(args.root, parse_prefixes(args.sequences))


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..eval.executor import run_tasks
    from ..eval.hpatches import check_matchers, coverage, parse_prefixes
    from ..eval.hpatches_report import markdown, mma_plots
    from ..eval.hpatches_stats import aggregate
    from .selections import policy_text

    dets = [d for d in args.detectors.split(",") if d]
    seqs = _check(args, dets)
    matchers = check_matchers(args.matcher.split(","))
    config = {"matchers": matchers, "max_pairs": args.max_pairs, "eps": args.eps}
    tasks = [(str(s.path), det, args.policy, args.weights, config) for s in seqs for det in dets]
    with tqdm(total=len(tasks), desc="hpatches", unit="task", disable=args.quiet, file=sys.stderr) as bar:
        rows = run_tasks(_task, tasks, args.jobs, args.executor, progress=lambda k: bar.update(1))
    agg = aggregate(rows, matchers)
    meta = {"root": args.root, "sequences": args.sequences, "n_sequences": len(seqs),
            **coverage(parse_prefixes(args.sequences), seqs), "detectors": dets,
            "policy": policy_text(args.policy, args.weights), "weights": args.weights,
            "matchers": list(matchers), "max_pairs": args.max_pairs, "eps": args.eps}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "hpatches.json").write_text(json.dumps({"meta": meta, **agg, "rows": rows}) + "\n")
    text = markdown(agg, meta)
    (out / "hpatches.md").write_text(text)
    if not mma_plots(agg, out):
        print("pixer-cv hpatches: matplotlib not installed, no mma_*.png", file=sys.stderr)
    print(text, end="")
    return 0
