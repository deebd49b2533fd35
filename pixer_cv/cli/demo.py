"""``pixer-cv demo``: the README's main job on the bundled defaults.

Runs frame-to-frame VO on the bundled KITTI sample with a detector bare, wrapped with wrap()'s
default (``default``: the no-learning spread, or ``--policy``), with PIXER's learned choice
(``pixer``, shipped weights) and the equal-count random / response / spread controls, prints the
table and writes PIXER's featureness overlay of the first frame.
"""
from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("demo", help="VO on the bundled sample: bare, wrap()'s default, PIXER and controls")
    p.add_argument("--detectors", default="ORB,FAST", help="comma-separated feature types")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--out", default="pixer_demo", help="output folder (table, overlays)")
    p.add_argument("--policy", default="auto",
                   help="the policy of the `default` row (default: auto, wrap()'s default); PIXER's "
                        "learned choice runs beside it as `pixer`")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--save-trajectories", default=None, metavar="DIR",
                   help="also write every run's trajectory and the ground truth (KITTI, TUM) under DIR")
    p.set_defaults(func=run)


def run(args) -> int:
    from tqdm import tqdm

    from ..data.sequences import load_sequence
    import functools

    from ..eval.table import default_make_detector, run_table
    from ..extras import install_command
    from ..runtime.pixer import Pixer
    from ..training.validate import heatmaps

    seq = load_sequence("sample")
    pixer = Pixer.from_pretrained()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    maps = heatmaps(pixer, seq.image(0), str(out / "frame0"))
    detectors = [d.strip() for d in args.detectors.split(",") if d.strip()]
    print(f"sequence: {seq.name} ({len(seq)} frames), model: {pixer}, policy: {args.policy}")
    from ..eval.table import DEFAULT_VARIANTS as VARIANTS

    with tqdm(total=len(detectors) * len(VARIANTS) * args.seeds, desc="demo", unit="run", disable=args.quiet,
              file=sys.stderr) as bar:
        make = functools.partial(default_make_detector, policy=args.policy)
        rows = run_table([seq], detectors, out, seeds=args.seeds, make_detector=make,
                         progress=lambda text: (bar.set_postfix_str(text), bar.update(1)),
                         trajectories=args.save_trajectories)
    print((out / "table.md").read_text(encoding="utf-8"))
    plot = trajectory_plot(seq, detectors[0], rows, out / "trajectory.png")
    print(f"wrote {out / 'table.md'}, {out / 'table.csv'}, overlays {maps['P']}, {maps['U']}, {maps['F']}"
          + (f" and {plot}" if plot else " (no trajectory plot: " + install_command("viz") + ")"))
    return 0


def trajectory_plot(seq, detector: str, rows, path: Path):
    """Top-down (x-z) trajectories of seed 0 — ground truth, bare, wrap()'s default, PIXER and the
    ``spread`` control, from the table's own runs — with ATE in the legend; None when
    matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from ..eval.metrics import align_trajectory

    names = {"baseline": "bare", "default": "default wrap()", "pixer": "PIXER", "spread": "spread (control)"}
    runs = {names[r.variant]: r.seeds[0] for r in rows if r.detector == detector and r.variant in names}
    fig, ax = plt.subplots(figsize=(6, 6))
    gt = seq.poses[:, :3, 3]
    ax.plot(gt[:, 0], gt[:, 2], "k-", lw=2.5, label="ground truth")
    for (label, res), style in zip(runs.items(), ("r--", "b-", "m:", "g-.")):
        est = align_trajectory(res.poses, res.gt_poses)[:, :3, 3]
        ax.plot(est[:, 0], est[:, 2], style, lw=1.5, label=f"{detector} {label}: ATE {res.ate_rmse_m:.3f} m")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{seq.name}: {detector}, seed 0 (aligned, GT scale)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
