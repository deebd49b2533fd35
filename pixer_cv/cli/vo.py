"""``pixer-cv vo`` and ``pixer-cv table``: monocular VO evaluation commands."""
from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path
from typing import Any, List


def register(subparsers: Any) -> None:
    """Add the ``vo`` and ``table`` sub-commands."""
    p = subparsers.add_parser(
        "vo",
        help="frame-to-frame monocular VO on a sequence (ATE/RPE/timing)",
        description="Frame-to-frame monocular VO (essential matrix, GT scale) with one detector.",
    )
    p.add_argument("seq_dir", help="sequence folder (pixer/KITTI/TUM/EuRoC layout) or 'sample'")
    p.add_argument("--detector", default="ORB", help="feature type (pixer_cv.features), default ORB")
    p.add_argument("--bare", action="store_true",
                   help="run the bare detector (default: wrapped with pixer_cv.wrap and --policy)")
    p.add_argument("--pixer", "--no-pixer", nargs=0, action=_Removed, help=argparse.SUPPRESS)
    p.add_argument("--p-t", type=float, default=None, help="PIXER probability threshold")
    p.add_argument("--sigma-t", type=float, default=None, help="PIXER uncertainty threshold")
    p.add_argument("--policy", default=None, help="policy of the wrapped detector: pixer (PIXER's learned choice), spread:0.5,pool=1 (half), spread:1000 (a budget), fixed:0,0.1, area-keep:0.5,score (default: auto, wrap()'s default)")
    p.add_argument(
        "--control", default=None,
        help="run an equal-count control instead of the wrapped detector: 'KIND:K' with KIND random, response, "
             "spread, ssc or quadtree (K in (0, 1] of the bare count), drawn from the candidates "
             "the wrapped detector would choose from (as `table` does)"
    )
    _common(p)
    p.add_argument("--json", dest="json_out", default=None, help="write results as JSON here")
    p.add_argument("--plot", default=None, help="write a top-down (x-z) trajectory plot (PNG)")
    p.set_defaults(func=cmd_vo)

    from ..eval.table import TABLE_I, VARIANTS

    t = subparsers.add_parser(
        "table",
        help="Table-I comparison: baseline / wrap()'s default / PIXER / equal-count controls (random, response, spread, ssc, quadtree)",
        description="Run the bare detector (baseline), wrap()'s default (default), PIXER's learned choice "
                    "(pixer) and equal-count controls for every sequence x detector.",
    )
    t.add_argument("seq_dirs", nargs="+", help="sequence folders (or 'sample')")
    t.add_argument("--detectors", default="ORB", help="comma-separated feature types, default ORB")
    t.add_argument("--p-t", type=float, default=None, help="PIXER probability threshold")
    t.add_argument("--sigma-t", type=float, default=None, help="PIXER uncertainty threshold")
    t.add_argument("--policy", default=None, help="policy, e.g. spread:0.5,pool=1 (half), spread:1000 (a budget), fixed:0,0.1, area-keep:0.5,score (default: auto)")
    _common(t)
    t.add_argument("--out", required=True, help="output folder for table.md / table.csv")
    t.add_argument("--jobs", type=int, default=1, help="worker processes (sequence × detector blocks)")
    t.add_argument("--executor", default="local",
                   help="local (a process pool, default) or ray[:ADDRESS]: where the blocks run "
                        "(pip install 'pixer_cv[cluster]' for ray)")
    t.add_argument("--variants", default=",".join(TABLE_I),
                   help=f"comma-separated subset of {','.join(VARIANTS)} (default: %(default)s)")
    t.set_defaults(func=cmd_table)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=int, default=3, help="number of seeds (median reported)")
    p.add_argument("--max-frames", type=int, default=None, help="use only the first N frames")
    p.add_argument("--sequence", default=None, help="KITTI sequence id when SEQ_DIR is the root")
    p.add_argument("--camera", default=None, help="TUM camera fr1/fr2/fr3 without calib.txt")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from ..eval.matching import ORDERS
    from ..eval.core import DEFAULT_ESTIMATOR, ESTIMATORS

    p.add_argument("--estimator", default=DEFAULT_ESTIMATOR, choices=ESTIMATORS,
                   help="essential-matrix estimator: cv2.RANSAC (default), USAC, or USAC with "
                        "PROSAC sampling over the --order")
    p.add_argument("--order", default="none", choices=ORDERS,
                   help="correspondence order given to the estimator (featureness: PIXER "
                        "min(S_cur, S_ref) best first; needs a policy that reads the maps, e.g. --policy pixer)")
    from ..eval.frontends import FRONTENDS

    p.add_argument("--frontend", default="matching", choices=[n.lower() for n in FRONTENDS.names()],
                   help="descriptor matching (default) or KLT tracking of the detector's keypoints")
    p.add_argument("--min-tracks", type=int, default=1500,
                   help="KLT: re-detect when fewer tracks survive (default %(default)s)")
    p.add_argument("--fb-check", action="store_true",
                   help="KLT: forward-backward check of every track (1 px)")
    p.add_argument("--start-step", type=int, default=3,
                   help="KLT: seed s starts at frame s*STEP (default %(default)s)")
    from ..eval.core import MATCHERS

    p.add_argument("--matcher", default="ratio", choices=MATCHERS,
                   help="matching front-end: kNN + ratio test (default) or brute-force "
                        "cross-check keeping the --best-n smallest distances")
    p.add_argument("--best-n", type=int, default=0,
                   help="crosscheck matcher: keep the N best matches (0 = all); frames with "
                        "fewer are counted as short_frames")
    p.add_argument("--frame-step", type=int, default=1,
                   help="use every STEP-th frame (a keyframe rule for 30 Hz hand-held "
                        "sequences; default %(default)s)")
    p.add_argument("--weights", default=None,
                   help="PIXER weight file (.pt or .onnx; default: the shipped weights)")
    p.add_argument("--backend", default="auto",
                   help="inference backend: auto (default), onnxruntime, onnxruntime-int8, torch, cv2.dnn")
    p.add_argument("--save-trajectories", default=None, metavar="DIR",
                   help="write the ground truth and every run's trajectory (KITTI and TUM files) "
                        "under DIR/<sequence>/, e.g. for evo_ape kitti DIR/SEQ/gt.kitti DIR/SEQ/RUN.kitti -a")


def _klt_options(args: argparse.Namespace):
    from ..eval.klt import KLTOptions

    return KLTOptions(min_tracks=args.min_tracks, fb_check=args.fb_check, start_step=args.start_step)


def _maker(args: argparse.Namespace):
    from ..eval.table import default_make_detector
    from ..runtime.pixer import Pixer

    if args.weights is not None or args.backend != "auto":
        Pixer.load(args.weights, backend=args.backend)  # fail fast: missing file, unknown backend
    return functools.partial(default_make_detector, p_t=args.p_t, sigma_t=args.sigma_t,
                             policy=args.policy, weights=args.weights, backend=args.backend)


def _load(path: str, args: argparse.Namespace):
    from ..data.sequences import load_sequence

    return load_sequence(
        path, max_frames=args.max_frames, sequence=args.sequence, camera=args.camera
    ).every(args.frame_step)


def _progress_bar(total: int, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", disable=quiet, file=sys.stderr, leave=False)


def cmd_vo(args: argparse.Namespace) -> int:
    """Run ``pixer-cv vo``."""
    from ..eval.controls import parse_control

    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if args.bare:
        ignored = [flag for flag, given in (("--policy", args.policy is not None), ("--p-t", args.p_t is not None),
                                             ("--sigma-t", args.sigma_t is not None), ("--control", args.control is not None),
                                             ("--weights", args.weights is not None)) if given]
        if ignored:
            raise ValueError(f"--bare runs the bare detector: {', '.join(ignored)} would be ignored; drop "
                             f"{'it' if len(ignored) == 1 else 'them'} or --bare")
    control = parse_control(args.control)
    klt = _klt_options(args)
    seq = _load(args.seq_dir, args)
    make = _maker(args)
    from ..eval.frontends import FRONTENDS, RunOptions
    from ..eval.core import VOConfig

    options = RunOptions(args.frontend, VOConfig(estimator=args.estimator, order=args.order,
                                                 matcher=args.matcher, best_n=args.best_n), klt)
    frontend = FRONTENDS.get(args.frontend)
    if control is not None:  # a control replaces PIXER: it draws from the same candidates, as in `table`
        from ..eval.table import control_detector

        make = control_detector(make, args.detector)
    from ..eval.executor import Interrupted, drop_partial
    from ..eval.report import write_text_atomic

    partial = None if not args.json_out else _partial_path(args.json_out)
    results = []
    try:
        for seed in range(args.seeds):
            detector = make(args.detector, not args.bare and control is None)
            with _progress_bar(len(seq), f"{seq.name} {args.detector} seed {seed}", args.quiet) as bar:
                results.append(frontend.run(seq, detector, options, seed=seed, control=control,
                                            shared=None, progress=bar.update))
            if args.save_trajectories:
                from ..eval.table import save_result

                variant = f"control-{args.control}" if args.control else ("baseline" if args.bare else _row_name(args))
                save_result(args.save_trajectories, seq, results[-1], args.detector, variant)
    except KeyboardInterrupt:  # keep the seeds that finished (their summary, with --json)
        stop = Interrupted(dict(enumerate(results)), args.seeds, unit="seeds")
        if partial is not None and results:
            summary = {**_summary(args, seq, results, control is None), "seeds_planned": args.seeds, "interrupted": True}
            stop.partial = str(write_text_atomic(partial, json.dumps(summary, indent=2) + "\n"))
        elif partial is not None:
            drop_partial(partial)  # none finished: no partial output, not a stale one
        raise stop from None

    summary = _summary(args, seq, results, control is None)
    print(
        f"{seq.name}: {args.detector} {_variant(args)}"
        f"{' (KLT)' if args.frontend == 'klt' else ''} | frames {len(seq)} "
        f"({summary['trajectory_length_m']:.1f} m) | ATE RMSE {summary['rmse_m']:.3f} m | "
        f"RPE rot {summary['rpe_rot_deg']:.3f} deg, dir {summary['rpe_trans_dir_deg']:.2f} deg | "
        f"KP {summary['kp_mean']:.0f} | {summary['frame_ms_median']:.1f} ms/frame (median) | "
        f"median of {args.seeds} seed(s)"
    )
    if args.json_out:
        write_text_atomic(args.json_out, json.dumps(summary, indent=2) + "\n")
        drop_partial(partial)  # an earlier stopped run's
    if args.plot:
        _plot(seq, results, args.plot, f"{seq.name} {args.detector} {_variant(args)}")
    return 0


def _partial_path(json_out: str) -> Path:
    """Where ``vo --json OUT`` keeps a stopped run's finished seeds: ``OUT`` with ``.partial``
    before its suffix (``vo.json`` → ``vo.partial.json``)."""
    out = Path(json_out)
    return out.with_name(f"{out.stem}.partial{out.suffix}")


def _summary(args: argparse.Namespace, seq: Any, results: List[Any], uncontrolled: bool) -> dict:
    """The JSON summary of ``vo``: medians over the seeds in ``results``."""
    from ..eval.report import median_of

    def med(key: str) -> float:
        return median_of(results, key)

    summary = {
        "sequence": seq.name,
        "path": args.seq_dir,
        "detector": args.detector,
        "wrapped": not args.bare and uncontrolled,
        "variant": _variant(args),
        "p_t": args.p_t,
        "sigma_t": args.sigma_t,
        "control": args.control,
        "estimator": args.estimator,
        "order": args.order,
        "frontend": args.frontend,
        "weights": args.weights,
        "frames": len(seq),
        "trajectory_length_m": results[0].trajectory_length_m,
        "seeds": len(results),
        "rmse_m": med("ate_rmse_m"),
        "rpe_rot_deg": med("rpe_rot_deg"),
        "rpe_trans_dir_deg": med("rpe_trans_dir_deg"),
        "kp_mean": med("kp_mean"),
        "frame_ms_median": med("frame_ms_median"),
        "frame_ms_mean": med("frame_ms_mean"),
        "rmse_m_per_seed": [r.ate_rmse_m for r in results],
        "per_seed": [r.summary() for r in results],
    }
    if results[0].mask_area_pct is not None:
        summary["mask_area_pct"] = med("mask_area_pct")
    return summary


def _variant(args: argparse.Namespace) -> str:
    """What ran, in words: ``control spread:1`` (a control replaces the wrapped detector),
    ``default`` (wrap()'s default), ``pixer`` (PIXER's learned choice), ``policy X`` or ``bare``."""
    if args.control:
        return f"control {args.control}"
    return "bare" if args.bare else _row_name(args)


def _row_name(args: argparse.Namespace) -> str:
    """The wrapped detector's name: ``pixer`` for PIXER's learned choice (``--policy pixer``, or
    weights with the default policy), ``default`` for wrap()'s default, else ``policy X``."""
    text = (args.policy or "auto").strip().lower()
    thresholds = args.p_t is not None or args.sigma_t is not None
    if thresholds:
        return "thresholds"
    if text == "pixer" or (text == "auto" and args.weights is not None):
        return "pixer"
    return "default" if text == "auto" else f"policy {args.policy}"


class _Removed(argparse.Action):
    """``--pixer`` / ``--no-pixer`` (before issue #46): refused with what to write instead."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} was removed: the detector is wrapped with wrap()'s default "
                     "unless you give --bare (the bare detector); --policy pixer runs PIXER's "
                     "learned choice")


def _plot(seq: Any, results: List[Any], path: str, title: str) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        from ..extras import install_command

        print(
            f"pixer-cv vo: --plot needs matplotlib ({install_command('viz')}); no plot written",
            file=sys.stderr,
        )
        return False
    from ..eval.metrics import align_trajectory

    fig, ax = plt.subplots(figsize=(6, 6))
    gt = seq.poses[:, :3, 3]
    ax.plot(gt[:, 0], gt[:, 2], "k-", lw=2, label="ground truth")
    for r in results:
        est = align_trajectory(r.poses, r.gt_poses)[:, :3, 3]
        ax.plot(est[:, 0], est[:, 2], "-", lw=1, label=f"seed {r.seed}: ATE {r.ate_rmse_m:.3f} m")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def cmd_table(args: argparse.Namespace) -> int:
    """Run ``pixer-cv table``."""
    from ..eval.table import run_table

    detectors = [d.strip() for d in args.detectors.split(",") if d.strip()]
    if not detectors:
        raise ValueError("--detectors is empty")
    klt = _klt_options(args)
    seqs = [_load(p, args) for p in args.seq_dirs]
    make = _maker(args)
    variants = tuple(v.strip().lower() for v in args.variants.split(",") if v.strip())
    from ..eval.executor import parse_executor

    parallel = args.jobs > 1 or parse_executor(args.executor)[0] != "local"
    total = len(seqs) * len(detectors) * (1 if parallel else len(variants) * args.seeds)
    from tqdm import tqdm

    with tqdm(total=total, desc="table", unit="run", disable=args.quiet, file=sys.stderr) as bar:

        def _tick(text: str) -> None:
            bar.set_postfix_str(text)
            bar.update(1)

        rows = run_table(
            seqs, detectors, args.out, make_detector=make, seeds=args.seeds, progress=_tick,
            jobs=args.jobs, estimator=args.estimator, order=args.order, variants=variants,
            frontend=args.frontend, klt=klt, matcher=args.matcher, best_n=args.best_n,
            trajectories=args.save_trajectories, executor=args.executor,
        )
    print(Path(args.out, "table.md").read_text(encoding="utf-8"))
    print(f"wrote {Path(args.out, 'table.md')} and {Path(args.out, 'table.csv')} ({len(rows)} rows)")
    return 0
