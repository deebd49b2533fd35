"""``pixer-cv demo``: the README's main job on the bundled defaults.

Runs frame-to-frame VO on the bundled KITTI sample with a detector bare, +PIXER (shipped
weights) and the equal-count random / response / spread controls, prints the table and writes a
featureness overlay of the first frame.
"""
from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("demo", help="VO with and without PIXER on the bundled sample (shipped weights)")
    p.add_argument("--detectors", default="ORB,FAST", help="comma-separated feature types")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--out", default="pixer_demo", help="output folder (table, overlays)")
    p.add_argument("--policy", default="auto",
                   help="PIXER policy (default: auto, the sweep-chosen default of wrap())")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from tqdm import tqdm

    from ..data.sequences import load_sequence
    import functools

    from ..eval.table import default_make_detector, run_table
    from ..runtime.pixer import Pixer
    from ..training.validate import heatmaps

    seq = load_sequence("sample")
    pixer = Pixer.from_pretrained()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    maps = heatmaps(pixer, seq.image(0), str(out / "frame0"))
    detectors = [d.strip() for d in args.detectors.split(",") if d.strip()]
    print(f"sequence: {seq.name} ({len(seq)} frames), model: {pixer}, policy: {args.policy}")
    from ..eval.table import VARIANTS

    with tqdm(total=len(detectors) * len(VARIANTS) * args.seeds, desc="demo", unit="run", disable=args.quiet,
              file=sys.stderr) as bar:
        make = functools.partial(default_make_detector, policy=args.policy)
        run_table([seq], detectors, out, seeds=args.seeds, make_detector=make,
                  progress=lambda text: (bar.set_postfix_str(text), bar.update(1)))
    print((out / "table.md").read_text(encoding="utf-8"))
    print(f"wrote {out / 'table.md'}, {out / 'table.csv'} and overlays {maps['P']}, {maps['U']}, {maps['F']}")
    return 0
