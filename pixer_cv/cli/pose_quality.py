"""``pixer-cv pose-quality``: two-view pose errors and failures of equal-count keypoint
selections, paired against the no-learning grid (issues #34, #40).

For every pair (i, i + step, or by ``--min-baseline``) of each posed sequence and each detector,
every selection — the bare detector, the policy (``default``: ``auto``, what ``wrap`` does),
PIXER's learned choice (``pixer``), each ``--candidate``, the
``--controls`` (spread, random, ssc, quadtree) and the ``position-prior`` when given — is
matched as the VO does and its relative pose estimated by the VO's pose core with the VO's
estimator default (plain RANSAC), over ``--seeds`` seeds. Per selection: median and p90 pose
error (max of rotation and translation-direction error), pose AUC at 5/10/20 degrees, failure
rate (no pose, or error > 10 degrees); against ``spread``: the primary statistic (mean
difference of log(error + 0.5 deg)), the failure-rate differences at 5/10/20 degrees with
cluster-bootstrap 95 % intervals, a sign test over frame pairs and the power line, per row and
pooled over detectors and sequences. Writes ``pose_quality.json``, ``pose_quality.md`` and
``pose_cdf.png``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..features import HANDCRAFTED as DETECTORS


def register(sub) -> None:
    p = sub.add_parser("pose-quality", help="paired two-view pose failures of equal-count selections",
                       description=__doc__.split("\n\n", 1)[1])
    p.add_argument("seq_dirs", nargs="+", help="posed sequences (any format `pixer-cv vo` reads, or 'sample')")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--step", default="1",
                   help="pair step: one value, or one per sequence (comma-separated), e.g. 1,5")
    p.add_argument("--frames", default=None, help="A:B — only frames A..B-1 of every sequence")
    p.add_argument("--stride", type=int, default=1, help="every N-th frame starts a pair")
    p.add_argument("--detectors", default=",".join(DETECTORS),
                   help="comma-separated feature types, each NAME[:key=number]... to configure a budget, "
                        "e.g. ORB:nfeatures=300,FAST:threshold=40 (default: %(default)s)")
    p.add_argument("--policy", default="auto",
                   help="the selection measured as `default` (auto: what pixer_cv.wrap does by default; "
                        "PIXER's learned choice is measured beside it as `pixer`)")
    p.add_argument("--weights", default=None,
                   help="PIXER's weight file (.pt or .onnx; default: shipped); with --policy auto, "
                        "the default row is PIXER of these weights, as wrap(weights=...)")
    p.add_argument("--candidate", action="append", default=[], metavar="NAME=POLICY[@WEIGHTS][@scale=S]",
                   help="another selection (repeatable), e.g. 'cal=auto@W.pt' or "
                        "'half=pixer@scale=0.5' (the network at inference_scale 0.5)")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--matcher", default="crosscheck", choices=("crosscheck", "ratio"))
    p.add_argument("--best-n", type=int, default=0,
                   help="crosscheck matcher: keep the N best matches (0 = all), as client code does")
    from ..eval.core import DEFAULT_ESTIMATOR, ESTIMATORS
    from ..eval.pose_quality import DEFAULT_CONTROLS, POINT_CONTROLS

    p.add_argument("--estimator", default=DEFAULT_ESTIMATOR, choices=ESTIMATORS,
                   help=f"essential-matrix estimator (default {DEFAULT_ESTIMATOR}: `pixer-cv vo`'s, cv2.RANSAC)")
    p.add_argument("--min-baseline", type=float, default=0.0,
                   help="> 0: pairs by ground-truth baseline (GT units) instead of --step: for every "
                        "--stride-th frame, the first later frame at least this far (within 30 frames)")
    p.add_argument("--controls", default=",".join(DEFAULT_CONTROLS),
                   help=f"no-learning selections measured (comma-separated, from {', '.join(POINT_CONTROLS)}; "
                        "must include spread, the reference)")
    p.add_argument("--position-prior", default=None, help="a PositionPrior JSON: adds that control")
    p.add_argument("--jobs", type=int, default=2, help="sequence × detector tasks in parallel processes")
    p.add_argument("--executor", default="local",
                   help="local (a process pool, default) or ray[:ADDRESS] (pip install 'pixer_cv[cluster]')")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def parse_candidate(text: str) -> Tuple[str, str, Optional[str], float]:
    """``NAME=POLICY[@WEIGHTS][@scale=S]`` → (name, policy text, weights path or None,
    inference scale)."""
    name, sep, rest = text.partition("=")
    policy, *tail = rest.split("@")
    weights, scale = None, 1.0
    for part in tail:
        if part.strip().startswith("scale="):
            try:
                scale = float(part.strip()[len("scale="):])
            except ValueError:
                scale = float("nan")
            if not 0.0 < scale <= 1.0:
                raise ValueError(f"--candidate scale must be in (0, 1], got {part!r}")
        elif part.strip() and weights is None:
            weights = part.strip()
        else:
            raise ValueError(f"--candidate must look like NAME=POLICY[@WEIGHTS][@scale=S], got {text!r}")
    if not sep or not name.strip() or not policy.strip():
        raise ValueError(f"--candidate must look like NAME=POLICY[@WEIGHTS][@scale=S], got {text!r}")
    return name.strip(), policy.strip(), weights, scale


def parse_frames(text: Optional[str]) -> Optional[Tuple[int, int]]:
    """``"A:B"`` → (A, B) with 0 ≤ A < B (None → None)."""
    if text is None:
        return None
    a, sep, b = text.partition(":")
    try:
        lo, hi = int(a), int(b)
    except ValueError:
        lo, hi = -1, -1
    if not sep or lo < 0 or hi <= lo:
        raise ValueError(f"--frames must look like A:B with 0 <= A < B, got {text!r}")
    return lo, hi


def cut(seq: Any, frames: Optional[Tuple[int, int]]) -> Any:
    """Frames A..B−1 of a sequence (the whole sequence for None)."""
    if frames is None:
        return seq
    from ..data.sequences import Sequence

    a, b = frames
    if b > len(seq):
        raise ValueError(f"{seq.name}: --frames {a}:{b} beyond its {len(seq)} frames")
    return Sequence(seq.name, seq.image_paths[a:b], seq.K, seq.poses[a:b], seq.timestamps[a:b],
                    seq.source_format, dict(seq.meta))


def _choices(policy: str, weights: Optional[str], candidates: Sequence[str]) -> List[Any]:
    """The ``default`` and ``pixer`` rows (:func:`~pixer_cv.cli.selections.policy_choices`),
    then each ``--candidate``."""
    from ..eval.pose_quality import Choice
    from ..policies import resolve_policy
    from ..runtime.pixer import Pixer
    from .selections import policy_choices

    models: Dict[Tuple[Optional[str], float], Any] = {}

    def model(path: Optional[str], scale: float = 1.0) -> Any:
        if (path, scale) not in models:
            models[(path, scale)] = Pixer.load(path, **({} if scale == 1.0 else {"inference_scale": scale}))
        return models[(path, scale)]

    out = policy_choices(policy, weights)
    for text in candidates:
        name, pol, w, scale = parse_candidate(text)
        out.append(Choice(name, resolve_policy(policy=pol, model=model(w, scale) if w is not None or scale != 1.0 else None),
                          model(w, scale)))
    return out


def describes(detector: Any) -> bool:
    """Whether ``detector.detectAndCompute`` returns descriptors (a bare FAST or GFTT does not)."""
    import cv2
    import numpy as np

    probe = np.zeros((96, 96), np.uint8)
    probe[24:72, 24:72] = 255
    try:
        _, des = detector.detectAndCompute(probe, None)
    except cv2.error:
        return False
    return des is not None or int(getattr(detector, "descriptorSize", lambda: 0)() or 0) > 0


def _task(seq_dir: str, frames: Optional[Tuple[int, int]], step: int, det: str, policy: str,
          weights: Optional[str], candidates: Sequence[str], config: Dict[str, Any],
          position_prior: Optional[str]) -> Dict[str, Any]:
    from .. import features
    from ..data.sequences import load_sequence
    from ..eval.pose_quality import PoseQualityConfig, evaluate_pose_quality

    seq = cut(load_sequence(seq_dir), frames)
    prior = None
    if position_prior is not None:
        from ..eval.position_prior import PositionPrior

        prior = PositionPrior.load(position_prior)
    res = evaluate_pose_quality(seq, features.create_spec(det), _choices(policy, weights, candidates),
                                PoseQualityConfig(step=step, **config), prior=prior)
    return {"sequence": seq.name, "path": seq_dir, "detector": det, "step": step, **res}


def _steps(text: str, n: int) -> List[int]:
    try:
        steps = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        steps = []
    if len(steps) == 1:
        steps *= n
    if len(steps) != n or min(steps) < 1:
        raise ValueError(f"--step needs one value >= 1, or one per sequence ({n}), got {text!r}")
    return steps


def _check(args: argparse.Namespace, dets: List[str]) -> None:
    from .. import features
    from ..data.sequences import load_sequence
    from ..eval.pose_quality import PoseQualityConfig

    if not dets:
        raise ValueError(f"--detectors is empty; available: {', '.join(features.available())}")
    for d in dets:
        features.parse_spec(d)  # an unknown name or a bad argument now
    blind = [d for d in dets if not describes(features.create_spec(d))]
    if blind:
        raise ValueError(f"{', '.join(blind)}: no descriptor, and pose-quality matches descriptors "
                         "(a detector paired with one, e.g. FAST = FAST + ORB)")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    from ..eval.executor import parse_executor

    parse_executor(args.executor)
    PoseQualityConfig(**_config(args))
    if args.min_baseline > 0 and args.step.strip() != "1":
        raise ValueError("give --step or --min-baseline, not both")
    frames = parse_frames(args.frames)
    for d in args.seq_dirs:
        cut(load_sequence(d), frames)  # a format or range error now, not in a worker
    for path in [args.weights] + [parse_candidate(c)[2] for c in args.candidate]:
        if path is not None and not Path(path).is_file():
            raise FileNotFoundError(f"weight file not found: {path}")
    names = ["default", "pixer"] + [parse_candidate(c)[0] for c in args.candidate]
    if len(set(names)) != len(names):
        raise ValueError(f"candidate names must be unique (and not 'default' or 'pixer'): {names}")
    _choices(args.policy, args.weights, args.candidate)  # policy errors now
    if args.position_prior is not None:
        from ..eval.position_prior import PositionPrior

        PositionPrior.load(args.position_prior)


def _config(args: argparse.Namespace) -> Dict[str, Any]:
    """The :class:`~pixer_cv.eval.pose_quality.PoseQualityConfig` fields the flags set (bar ``step``)."""
    return {"seeds": args.seeds, "matcher": args.matcher, "estimator": args.estimator,
            "stride": args.stride, "best_n": args.best_n, "min_baseline": args.min_baseline,
            "controls": tuple(c.strip() for c in args.controls.split(",") if c.strip())}


def run(args: argparse.Namespace) -> int:
    from ..eval.executor import Stopped, drop_partial, write_partial
    from ..eval.report import write_text_atomic
    from ..eval.pose_quality import paired_vs
    from .selections import policy_text

    dets = [d for d in args.detectors.split(",") if d]
    _check(args, dets)
    steps = _steps(args.step, len(args.seq_dirs))
    frames = parse_frames(args.frames)
    config = _config(args)
    tasks = [(d, frames, s, det, args.policy, args.weights, tuple(args.candidate), config, args.position_prior)
             for d, s in zip(args.seq_dirs, steps) for det in dets]
    names = [f"{d} {det}" for d, s in zip(args.seq_dirs, steps) for det in dets]
    try:
        rows = _run_tasks(tasks, args.jobs, args.quiet, args.executor, names)
    except Stopped as stop:  # interrupted, or a task raised: keep the rows that finished
        stop.partial = write_partial(Path(args.out) / "pose_quality.partial.json",
                                     [stop.done[k] for k in sorted(stop.done)])
        raise
    by_seq: Dict[str, List[Dict[str, Any]]] = {}
    for r in rows:
        by_seq.setdefault(r["sequence"], []).append(r)
    pooled = {"by_sequence": {s: paired_vs(rs) for s, rs in by_seq.items()}, "all": paired_vs(rows)}
    meta = {"seq_dirs": args.seq_dirs, "steps": steps, "frames": args.frames, "detectors": dets,
            "policy": policy_text(args.policy, args.weights), "weights": args.weights,
            "candidates": args.candidate, **config, "position_prior": args.position_prior}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "pose_quality.json", json.dumps({"meta": meta, "rows": rows, "pooled": pooled}) + "\n")
    from ..eval.pose_report import cdf_plot, markdown

    text = markdown(rows, pooled, meta)
    write_text_atomic(out / "pose_quality.md", text)
    if not cdf_plot(rows, out / "pose_cdf.png"):
        print("pixer-cv pose-quality: matplotlib not installed, no pose_cdf.png", file=sys.stderr)
    drop_partial(out / "pose_quality.partial.json")  # an earlier stopped run's
    print(text, end="")
    return 0


def _run_tasks(tasks: List[tuple], jobs: int, quiet: bool, executor: Optional[str] = None,
               names: Optional[List[str]] = None) -> List[Dict[str, Any]]:
    """Tasks on the executor (:mod:`pixer_cv.eval.executor`; in this process when ``jobs`` is 1
    and it is local), a progress bar as they finish; rows in task order."""
    from tqdm import tqdm

    from ..eval.executor import run_tasks

    with tqdm(total=len(tasks), desc="pose-quality", unit="task", disable=quiet, file=sys.stderr) as bar:
        return run_tasks(_task, tasks, jobs, executor, progress=lambda k: bar.update(1), names=names)
