"""``pixer-cv train {stage1,stage2,stage3,all}``."""
from __future__ import annotations

import argparse
import json

STEP_PRESETS = {"small": (30, 20, 20), "default": (4000, 1500, 1000)}


def _steps(text: str) -> tuple:
    if text in STEP_PRESETS:
        return STEP_PRESETS[text]
    try:
        parts = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--steps must be an integer, three comma-separated integers, or one of {sorted(STEP_PRESETS)}"
        ) from None
    if any(p <= 0 for p in parts) or len(parts) not in (1, 3):
        raise argparse.ArgumentTypeError("--steps values must be positive (N or N1,N2,N3)")
    return parts * 3 if len(parts) == 1 else parts


def _default(name: str):
    """The :class:`~pixer_cv.training.trainer.TrainConfig` default of ``name`` (one source)."""
    import dataclasses

    from ..training.config import TrainConfig

    return {f.name: f.default for f in dataclasses.fields(TrainConfig)}[name]


def register(sub) -> None:
    p = sub.add_parser("train", help="train PIXER (SiLK → Bayesian SiLK → uncertainty head)")
    p.add_argument("stage", choices=["stage1", "stage2", "stage3", "all"])
    p.add_argument("--data", required=True, help="folder of training images (searched recursively)")
    p.add_argument("--out", required=True, help="run directory (one sub-folder per stage)")
    p.add_argument("--preset", default="lite")
    p.add_argument("--steps", type=_steps, default=STEP_PRESETS["default"],
                   help="N, N1,N2,N3 or a preset: small (30,20,20) / default (4000,1500,1000)")
    p.add_argument("--resume", action="store_true", help="continue from <out>/<stage>/latest.pt")
    p.add_argument("--force", action="store_true", help="discard an existing run in --out")
    p.add_argument("--seed", type=int, default=_default("seed"))
    p.add_argument("--batch-size", type=int, default=_default("batch_size"))
    p.add_argument("--crop", type=int, default=_default("crop"))
    p.add_argument("--lr", type=float, default=_default("lr"))
    p.add_argument("--ckpt-every", type=int, default=_default("ckpt_every"))
    p.add_argument("--max-minutes", type=float, default=None, help="wall-time limit per stage")
    p.add_argument("--mc-samples", type=int, default=_default("mc_samples"), help="stage 3: Monte-Carlo passes (≥ 20)")
    p.add_argument("--kl-weight", type=float, default=_default("kl_weight"))
    p.add_argument("--max-images", type=int, default=None)
    p.add_argument("--prior-scale", type=float, default=_default("prior_scale"),
                   help="stages 2-3: σ of the Gaussian weight prior (default %(default)s)")
    p.add_argument("--init-scale", type=float, default=_default("init_scale"),
                   help="stages 2-3: initial posterior σ (default %(default)s)")
    p.add_argument("--rho-lr", type=float, default=_default("rho_lr"),
                   help="stage 2: learning rate of the variational log-σ parameters (default %(default)s)")
    p.add_argument("--u-target", default=_default("u_target"),
                   choices=["variance", "relative-variance", "logit-variance"],
                   help="stage 3: what U imitates (default %(default)s; see the model card)")
    p.add_argument("--u-at-median", type=float, default=None,
                   help="stage 3: scale U so that it is this value at the median training cell "
                        "(e.g. 0.10: the paper's sigma_t = 0.10 keeps the more certain half)")
    p.add_argument("--u-median-over", default=_default("u_median_over"), choices=["all", "featureful"],
                   help="stage 3, with --u-at-median: the median over all cells or over the "
                        "featureful ones (P in its top quartile: where keypoints are)")
    p.add_argument("--v-ref-quantile", type=float, default=_default("v_ref_quantile"),
                   help="stage 3: MC-variance quantile that maps to U = 1 (default %(default)s)")
    p.add_argument("--init", default=None, metavar="WEIGHTS",
                   help="stage 1: start from this weight file (.pt, e.g. the shipped one) to fine-tune")
    p.add_argument("--device", default="cpu",
                   help="cpu (default), cuda, cuda:N, or auto (CUDA when available)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)
    register_validate(sub)


def run(args) -> int:
    from ..training.pipeline import STAGES, run_stage
    from ..training.trainer import TrainConfig

    if args.crop % 8 or args.crop < 32:
        raise ValueError(f"--crop must be a multiple of 8 and ≥ 32, got {args.crop}")
    from ..training.trainer import resolve_device

    resolve_device(args.device)  # fail before any stage starts
    if args.init is not None and args.stage not in ("stage1", "all"):
        raise ValueError("--init applies to stage 1 (or 'all'): later stages start from the run's stage 1")
    stages = STAGES if args.stage == "all" else (args.stage,)
    for stage in stages:
        steps = args.steps[STAGES.index(stage)]
        init = args.init if stage == "stage1" else None
        cfg = TrainConfig(stage=stage, data=args.data, out=args.out, preset=args.preset, steps=steps,
                          batch_size=args.batch_size, crop=args.crop, lr=args.lr, seed=args.seed,
                          ckpt_every=args.ckpt_every, max_minutes=args.max_minutes,
                          mc_samples=args.mc_samples, kl_weight=args.kl_weight,
                          prior_scale=args.prior_scale, init_scale=args.init_scale,
                          rho_lr=args.rho_lr, v_ref_quantile=args.v_ref_quantile,
                          u_target=args.u_target, u_at_median=args.u_at_median,
                          u_median_over=args.u_median_over,
                          max_images=args.max_images, device=args.device, init=init)
        summary = run_stage(cfg, resume=args.resume, force=args.force, progress=not args.no_progress)
        print(json.dumps(summary))
    return 0


def register_validate(sub) -> None:
    p = sub.add_parser("validate", help="validation numbers of trained weights (model card)")
    p.add_argument("--weights", required=True)
    p.add_argument("--run", default=None, help="run directory (for the stage-3 MC comparison)")
    p.add_argument("--data", required=True, help="image folder; its held-out split is used")
    p.add_argument("--pairs", type=int, default=50)
    p.add_argument("--json", default=None)
    p.set_defaults(func=run_validate)


def run_validate(args) -> int:
    from ..training.validate import validate_run

    result = validate_run(args.weights, args.run, args.data, pairs=args.pairs)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0
