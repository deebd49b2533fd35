"""Per-candidate summary of the featureness-model experiments (indomain_finetune.sh,
indomain_u_scale.sh): for each model × sequence × policy, how many of the five hand-crafted
detectors keep at least as many ground-truth-correct matches as the `spread` control (same
count, same grid, ranked by detector response), the mean ratio pixer / spread of correct
matches, and whether the precision by S quintile rises from Q1 to Q5 (for how many detectors).

    python experiments/indomain_summary.py > results/indomain_finetune/summary.md
"""
from __future__ import annotations

import json
from pathlib import Path

R = Path(__file__).resolve().parents[1] / "results" / "indomain_finetune"
MODELS = ("shipped", "variance", "relative-variance", "logit-variance", "variance_median",
          "logit-variance_median")
POLICIES = ("spread-keep", "budget", "veto-spread")


def main() -> None:
    print("| model (U target) | sequence | policy | detectors ≥ `spread` (correct matches) | "
          "correct matches pixer / spread (mean) | S-quintile precision Q1 < Q5 | rises monotonically |")
    print("|---|---|---|---|---|---|---|")
    for m in MODELS:
        for pol in POLICIES:
            for seq in ("kitti", "desk"):
                f = R / f"mq_{m}_{pol}_{seq}.json"
                if not f.is_file():
                    continue
                res = json.loads(f.read_text())["results"]
                ge = sum(r["pixer"]["correct_per_pair"] >= r["spread"]["correct_per_pair"] for r in res.values())
                ratio = sum(r["pixer"]["correct_per_pair"] / r["spread"]["correct_per_pair"]
                            for r in res.values()) / len(res)
                rises = sum(r["by_rank"]["S"][4] > r["by_rank"]["S"][0] for r in res.values())
                mono = sum(all(b >= a for a, b in zip(r["by_rank"]["S"], r["by_rank"]["S"][1:]))
                           for r in res.values())
                name = "KITTI 00" if seq == "kitti" else "desk"
                print(f"| {m} | {name} | `{pol}` | {ge} of {len(res)} | {ratio:.3f} | {rises} of {len(res)} | "
                      f"{mono} of {len(res)} |")


if __name__ == "__main__":
    main()
