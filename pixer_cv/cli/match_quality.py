"""``pixer-cv match-quality``: ground-truth match correctness of keypoint selections (no VO).

For each detector and frame pair (GT baseline ≥ ``--min-baseline``), every selection of
:data:`pixer_cv.eval.match_quality.SELECTIONS` keeps the same number of keypoints per frame;
their ratio-test matches are scored against the ground-truth epipolar geometry (Sampson
distance < ``--threshold`` px). Writes ``match_quality.json`` and ``match_quality.md``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

from ..features import HANDCRAFTED as DETECTORS  # noqa: E402


def register(sub) -> None:
    p = sub.add_parser("match-quality", help="GT epipolar correctness of equal-count keypoint selections",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("seq_dir", help="sequence with GT poses (any format `pixer-cv vo` reads, or 'sample')")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--min-baseline", type=float, required=True,
                   help="GT camera-centre distance of a pair, in GT units (m): e.g. 0.5 on KITTI")
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--policy", default="pixer",
                   help="keypoint-level policy measured as `pixer` (default: pixer, PIXER's learned choice "
                        "of --weights; this instrument scores PIXER's maps against match correctness)")
    p.add_argument("--weights", default=None, help="weight file (.pt or .onnx; default: shipped)")
    p.add_argument("--keep", type=float, default=0.7,
                   help="fraction kept on frames where the policy keeps everything")
    p.add_argument("--stride", type=int, default=1, help="take every N-th frame as a pair's first")
    p.add_argument("--threshold", type=float, default=1.0, help="Sampson distance (px) of a correct match")
    p.add_argument("--jobs", type=int, default=2, help="detectors in parallel processes")
    p.add_argument("--executor", default="local",
                   help="local (a process pool, default) or ray[:ADDRESS] (pip install 'pixer_cv[cluster]')")
    p.add_argument("--position-prior", default=None,
                   help="a PositionPrior JSON (experiments/fit_position_prior.py): adds the "
                        "position-prior control")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _task(seq_dir: str, det: str, policy: str, weights: Optional[str], keep: float,
          min_baseline: float, stride: int, threshold: float,
          position_prior: Optional[str] = None) -> Dict[str, Any]:
    from .. import features
    from ..data.sequences import load_sequence
    from ..eval.match_quality import evaluate_selections, pairs_by_baseline
    from ..policies import resolve_policy
    from ..runtime.pixer import Pixer

    seq = load_sequence(seq_dir)
    pixer = Pixer.load(weights)
    pairs = pairs_by_baseline(seq.centres, min_baseline, stride=stride)
    prior = None
    if position_prior is not None:
        from ..eval.position_prior import PositionPrior

        prior = PositionPrior.load(position_prior)
    return evaluate_selections(seq, features.create(det), pixer, resolve_policy(policy=policy, model=pixer), pairs,
                               keep=keep, threshold_px=threshold, prior=prior)


def _check(args: argparse.Namespace, dets: List[str]) -> None:
    from .. import features
    from ..policies import parse_policy

    policy = parse_policy(args.policy)
    if not policy.selects():
        raise ValueError(f"--policy {args.policy!r} works on image areas; give a keypoint-level policy "
                         "(spread:..., auto)")
    unknown = [d for d in dets if d.upper() not in features.available()]
    if unknown or not dets:
        raise ValueError(f"unknown feature type(s) {unknown or dets}; available: {', '.join(features.available())}")
    if not 0.0 < args.keep <= 1.0 or args.min_baseline <= 0 or args.stride < 1 or args.threshold <= 0 \
            or args.jobs < 1:
        raise ValueError("need 0 < --keep <= 1, --min-baseline > 0, --stride >= 1, --threshold > 0, --jobs >= 1")
    from ..data.sequences import load_sequence

    load_sequence(args.seq_dir)  # any format error now, not in a worker
    if args.weights is not None and not Path(args.weights).is_file():
        raise FileNotFoundError(f"weight file not found: {args.weights}")
    if args.position_prior is not None:
        from ..eval.position_prior import PositionPrior

        PositionPrior.load(args.position_prior)  # a missing or foreign file fails now


def markdown(res: Dict[str, Dict[str, Any]], meta: Dict[str, Any]) -> str:
    """The Markdown report of :func:`run` (selection table, then precision by rank quintile)."""
    from ..eval.match_quality import RANKED_QUANTITIES, SELECTIONS

    dets = list(res)
    lines = [f"Match correctness on `{meta['seq_dir']}`: policy `{meta['policy']}` (keep {meta['keep']} "
             f"where it keeps all), pairs with GT baseline ≥ {meta['min_baseline']}, stride "
             f"{meta['stride']}, Sampson < {meta['threshold']} px. Per pair: keypoints per frame, "
             "ratio-test matches, correct matches, precision, 64-px cells holding a correct match.", "",
             "| detector | selection | KP/frame | matches | correct | precision | cells |",
             "|---|---|---|---|---|---|---|"]
    for d in dets:
        for name in [n for n in (*SELECTIONS, "position-prior") if n in res[d]]:
            r = res[d][name]
            lines.append(f"| {d} | {name} | {r['kp_per_frame']:.0f} | {r['matches_per_pair']:.1f} | "
                         f"{r['correct_per_pair']:.1f} | {r['precision']:.3f} | {r['cells_per_pair']:.1f} |")
    lines.append(f"\npairs: {res[dets[0]]['all']['pairs']}")
    lines += ["", "Precision of all ratio-test matches by quintile of the current keypoint's "
              "within-frame rank (Q1 = lowest S / P / U / response):", "",
              "| detector | ranked by | Q1 | Q2 | Q3 | Q4 | Q5 |", "|---|---|---|---|---|---|---|"]
    for d in dets:
        for key in RANKED_QUANTITIES:
            lines.append(f"| {d} | {key} | " + " | ".join(f"{v:.3f}" for v in res[d]["by_rank"][key]) + " |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from ..eval.executor import Stopped, drop_partial, parse_executor, run_tasks, write_partial
    from ..eval.report import write_text_atomic

    dets = [d for d in args.detectors.split(",") if d]
    _check(args, dets)
    parse_executor(args.executor)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    task_args = (args.policy, args.weights, args.keep, args.min_baseline, args.stride, args.threshold,
                 args.position_prior)
    from tqdm import tqdm

    try:
        with tqdm(total=len(dets), desc="match-quality", unit="detector", disable=args.quiet,
                  file=sys.stderr) as bar:
            rows = run_tasks(_task, [(args.seq_dir, d, *task_args) for d in dets], args.jobs, args.executor,
                             progress=lambda k: bar.update(1), names=[f"{args.seq_dir} {d}" for d in dets])
    except Stopped as stop:  # interrupted, or a detector raised: keep the detectors that finished
        stop.partial = write_partial(out / "match_quality.partial.json",
                                     {dets[k]: stop.done[k] for k in sorted(stop.done)})
        raise
    res = dict(zip(dets, rows))
    meta = {k: getattr(args, k) for k in ("seq_dir", "policy", "weights", "keep", "min_baseline",
                                          "stride", "threshold", "position_prior")}
    if args.policy.strip().lower() in ("auto", "pixer"):  # what the word meant with these weights
        from ..policies import resolve_policy
        from ..runtime.pixer import Pixer

        word = args.policy.strip().lower()
        meta["policy"] = f"{word} = {resolve_policy(policy=word, model=Pixer.load(args.weights))!r}"
    write_text_atomic(out / "match_quality.json", json.dumps({"meta": meta, "results": res}, indent=1) + "\n")
    text = markdown(res, meta)
    write_text_atomic(out / "match_quality.md", text)
    drop_partial(out / "match_quality.partial.json")  # an earlier stopped run's
    print(text, end="")
    return 0
