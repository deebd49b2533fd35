"""Issue #40 items 5-6: the declared comparison over every budget and estimator, and the rule's
choice (results/pose_quality_budgets/DECLARED.md, committed before the dev runs).

    python experiments/budgets_report.py [--root results/pose_quality_budgets]

Reads ``<root>/<seq>_<budget>_<estimator>/pose_quality.json`` (``bash experiments/run_budgets.sh``)
and writes ``<root>/report.md`` and ``<root>/choice.json``:

* per budget × estimator, the **best no-learning control**: of ``spread``, ``ssc``, ``quadtree``,
  ``autogrid`` the lowest pooled primary statistic (mean Δ log(error + 0.5°) vs ``spread``) on
  the training sequences alone (fixed before the dev rows are read);
* every learned candidate against that control: the primary statistic with its 95 % cluster
  bootstrap interval pooled over training + dev, per dev sequence, the failure differences at
  5/10/20°, and the power line (the smallest failure reduction the run resolves);
* the rule: the lowest pooled primary statistic wins if its interval against the best control
  lies below zero and no dev row is worse than the control beyond its interval; otherwise the
  cheaper choice (the control) wins. A budget or estimator not run is reported as missing.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pixer_cv.eval.pose_quality import paired_vs  # noqa: E402

TRAINING = ("kitti06", "kitti01", "7scenes")
DEV = ("kitti", "desk")
CONTROLS = ("spread", "ssc", "quadtree", "autogrid")
LEARNED = ("pixer", "S-ssc", "S-quadtree", "S-autogrid")
BUDGETS = ("full", "600", "300", "150")
ESTIMATORS = ("ransac", "usac")


def load(root: Path, seq: str, budget: str, est: str) -> Optional[List[Dict[str, Any]]]:
    path = root / f"{seq}_{budget}_{est}" / "pose_quality.json"
    return json.loads(path.read_text())["rows"] if path.is_file() else None


def fmt(stat: Dict[str, Any]) -> str:
    lo, hi = stat["interval"]
    return f"{stat['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def fail_fmt(d: Dict[str, Any]) -> str:
    lo, hi = d["interval"]
    return f"{100 * d['diff']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def compare(root: Path, budget: str, est: str, n_boot: int) -> Optional[Dict[str, Any]]:
    train = {s: load(root, s, budget, est) for s in TRAINING}
    dev = {s: load(root, s, budget, est) for s in DEV}
    missing = [s for s, r in {**train, **dev}.items() if r is None]
    if missing:
        return {"missing": missing}
    train_rows = [r for rows in train.values() for r in rows]
    all_rows = train_rows + [r for rows in dev.values() for r in rows]
    vs_spread = paired_vs(train_rows, reference="spread", n_boot=n_boot)
    score = {c: (0.0 if c == "spread" else vs_spread[c]["log_error_diff"]["mean"]) for c in CONTROLS}
    best = min(CONTROLS, key=lambda c: (score[c], CONTROLS.index(c)))
    pooled = paired_vs(all_rows, reference=best, n_boot=n_boot)
    per_dev = {s: paired_vs(rows, reference=best, n_boot=n_boot) for s, rows in dev.items()}
    bare = paired_vs(all_rows, reference="spread", n_boot=n_boot)["bare"]
    out: Dict[str, Any] = {"best_control": best, "control_scores_on_training": score,
                           "bare_vs_spread": bare["log_error_diff"], "candidates": {}}
    for cand in LEARNED + tuple(c for c in CONTROLS if c != best):
        p = pooled[cand]
        out["candidates"][cand] = {
            "learned": cand in LEARNED, "pooled": p["log_error_diff"],
            "fail": {k: v for k, v in p["failure_diffs"].items()}, "power": p["power"],
            "cases": p["cases"], "clusters": p["clusters"], "reference_fail_rate": p["reference_failure_rate"],
            "dev": {s: per_dev[s][cand]["log_error_diff"] for s in DEV}}
    ranked = sorted(out["candidates"], key=lambda c: out["candidates"][c]["pooled"]["mean"])
    winner = best
    for cand in ranked:
        c = out["candidates"][cand]
        if c["pooled"]["mean"] >= 0:
            break
        below = c["pooled"]["interval"][1] < 0
        no_dev_harm = all(d["interval"][0] <= 0 for d in c["dev"].values())
        if below and no_dev_harm:
            winner = cand
            break
    out["rule_choice"] = winner
    return out


def report(results: Dict[str, Dict[str, Any]]) -> str:
    lines = ["# pose-quality at every budget: the declared comparison (issue #40)", "",
             "Command: `bash experiments/run_budgets.sh && python experiments/budgets_report.py`. "
             "Primary statistic: mean per-case Δ log(error + 0.5°) of the candidate minus the **best "
             "no-learning control** (chosen on the training sequences at that budget and estimator), "
             "negative = better, 95 % cluster bootstrap over frame pairs; pooled over training (KITTI 06, "
             "KITTI 01, 7-Scenes) + dev (KITTI 00, desk). Fail Δ in points at 10°; *resolves*: the "
             "smallest failure reduction at 10° relative to the control's rate the pooled run detects "
             "(80 % power, two-sided 5 %). Rule (DECLARED.md): the lowest pooled statistic wins if its "
             "interval is below 0 and no dev row is worse beyond its interval; else the cheaper (the control).", ""]
    for key, res in results.items():
        budget, est = key.split("/")
        lines += [f"## {budget} keypoints, `{est}`", ""]
        if "missing" in res:
            lines += [f"Not run: {', '.join(res['missing'])}.", ""]
            continue
        sc = ", ".join(f"{c} {v:+.3f}" for c, v in res["control_scores_on_training"].items())
        lines += [f"Best no-learning control (training, vs spread): **{res['best_control']}** ({sc}). "
                  f"Bare vs spread (pooled): {fmt(res['bare_vs_spread'])}.", "",
                  "| candidate | learned | pooled Δ log err vs control | KITTI 00 | desk | fail Δ 5° | fail Δ 10° | fail Δ 20° | control fail % | resolves | cases / clusters |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for cand, c in sorted(res["candidates"].items(), key=lambda kv: kv[1]["pooled"]["mean"]):
            rel = c["power"]["relative"]
            lines.append(
                f"| {cand} | {'yes' if c['learned'] else 'no'} | {fmt(c['pooled'])} | {fmt(c['dev']['kitti'])} | "
                f"{fmt(c['dev']['desk'])} | {fail_fmt(c['fail']['5'])} | {fail_fmt(c['fail']['10'])} | "
                f"{fail_fmt(c['fail']['20'])} | {100 * c['reference_fail_rate']:.1f} | "
                f"{'—' if rel != rel or rel == float('inf') else f'{100 * rel:.0f} %'} | {c['cases']} / {c['clusters']} |")
        lines += ["", f"Rule's choice: **{res['rule_choice']}**.", ""]
    return "\n".join(lines) + "\n"


def readme(results: Dict[str, Dict[str, Any]]) -> str:
    """The README's lines: the default (`pixer`) and the rule's choice against the best
    no-learning control, per budget, with the interval and the power line."""
    lines = ["| keypoints | estimator | best no-learning control | default `wrap()` vs it: Δ log error [95 % CI] | fail Δ 10° (points) | resolves | rule's choice |",
             "|---|---|---|---|---|---|---|"]
    for key, res in results.items():
        if "missing" in res:
            continue
        budget, est = key.split("/")
        c = res["candidates"]["pixer"]
        rel = c["power"]["relative"]
        lines.append(f"| {budget} | {est} | {res['best_control']} | {fmt(c['pooled'])} | {fail_fmt(c['fail']['10'])} | "
                     f"{'—' if rel != rel or rel == float('inf') else f'≥ {100 * rel:.0f} %'} | {res['rule_choice']} |")
    done = sum(1 for r in results.values() if "missing" not in r)
    lines += ["", f"Pooled over 3 training and 2 dev sequences, all detectors, 3 seeds; {done} of "
              f"{len(results)} budget × estimator cells run. Negative = the default's poses are better. "
              "`python experiments/budgets_report.py` (results/pose_quality_budgets/report.md)."]
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=str(ROOT / "results" / "pose_quality_budgets"))
    ap.add_argument("--n-boot", type=int, default=2000)
    args = ap.parse_args(argv)
    root = Path(args.root)
    results = {f"{b}/{e}": compare(root, b, e, args.n_boot) for b in BUDGETS for e in ESTIMATORS}
    (root / "choice.json").write_text(json.dumps(results, indent=1) + "\n")
    (root / "report.md").write_text(report(results))
    (root / "readme.md").write_text(readme(results))
    print(report(results), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
