"""Issues #40 / #46: the declared comparison over every budget and estimator, and the rule's
choice (results/pose_quality_budgets/DECLARED.md and DECLARED_46.md, committed before the runs).

    python experiments/budgets_report.py [--root results/pose_quality_budgets]

Reads ``<root>/<seq>_<budget>_<estimator>/pose_quality.json`` (``bash experiments/run_budgets.sh``),
joins a cell's ``<cell>_autogrid32/`` supplement case by case (its ``spread`` and ``pixer`` rows
checked equal to the cell's: a determinism check), and writes ``<root>/report.md``,
``<root>/choice.json`` and ``<root>/readme.md``. The rule is :mod:`pixer_cv.eval.budget_rule`:

* per budget × estimator, the **best no-learning control** C: of ``spread``, ``ssc``,
  ``quadtree``, ``autogrid`` the lowest pooled primary statistic (mean Δ log(error + 0.5°) vs
  ``spread``) on the training sequences alone;
* every candidate (the learned ones and ``autogrid32``) against C: the primary statistic with its
  95 % cluster-bootstrap interval pooled over training + dev, per dev sequence, the failure
  differences at 5/10/20° and the power line;
* the choice (no fall-through), the count rows (``results/count_default``), the cost
  (``cost.json``, ``experiments/selection_cost.py``) and the one-default sentence.

Where a cell has no ``autogrid32`` rows (the full-count ``ransac`` cell when its supplement was
not run), they are ``spread``'s **by construction** when every frame's target n satisfies
n ≥ H·W / 1024 (then max(32, ⌊√(H·W/n)⌋) = 32: the same candidates, key and cell, so the same
indices); the report checks that on every frame of the cell, says so, and otherwise leaves the
cell without ``autogrid32``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pixer_cv.eval.budget_rule import CONTROLS, Evidence, best_control, choose, count_row_ok, one_default  # noqa: E402
from pixer_cv.eval.pose_quality import paired_vs  # noqa: E402

TRAINING = ("kitti06", "kitti01", "7scenes")
DEV = ("kitti", "desk")
LEARNED = ("pixer", "S-ssc", "S-quadtree", "S-autogrid")
NEW = "autogrid32"
"""Issue #46's declared no-learning candidate (DECLARED_46.md): wrap()'s default if chosen."""
CANDIDATES = LEARNED + (NEW,)
BUDGETS = ("full", "600", "300", "150")
ESTIMATORS = ("ransac", "usac")
COUNT_ROWS = {"pixer": "pixer", NEW: "spread"}
"""Candidate → the ``results/count_default`` variant whose rows are its count rows: the learned
default's own rows; for ``autogrid32`` the ``spread`` control's (the count rows are at the
client's full count, where it is the 32-px grid whenever n ≥ H·W/1024 — ≥ 456 on KITTI, ≥ 300 on
7-Scenes, ≥ 353 on the desk — the grid those rows ran)."""


def _shape(path: str) -> Tuple[int, int]:
    import cv2

    from pixer_cv.data.sequences import load_sequence

    seq = load_sequence(path)
    img = cv2.imread(str(seq.image_paths[0]), cv2.IMREAD_GRAYSCALE)
    return int(img.shape[0]), int(img.shape[1])


def _same(a: Dict[str, Any], b: Dict[str, Any]) -> bool:
    return a["error"] == b["error"] and a["keypoints"] == b["keypoints"]


def load_cell(root: Path, seq: str, budget: str, est: str, notes: List[str]) -> Optional[List[Dict[str, Any]]]:
    """The cell's rows with ``autogrid32`` joined (module docstring); None when not run."""
    path = root / f"{seq}_{budget}_{est}" / "pose_quality.json"
    if not path.is_file():
        return None
    rows = json.loads(path.read_text())["rows"]
    if all(NEW in r["per_pair"] for r in rows):
        return rows
    sup = root / f"{seq}_{budget}_{est}_{NEW}" / "pose_quality.json"
    if sup.is_file():
        extra = {(r["path"], r["detector"]): r for r in json.loads(sup.read_text())["rows"]}
        bad = []
        for r in rows:
            s = extra.get((r["path"], r["detector"]))
            if s is None or s["pairs"] != r["pairs"]:
                raise ValueError(f"{sup}: no row with the pairs of {r['path']} {r['detector']}")
            for name in ("spread", "pixer"):
                if not _same(s["per_pair"][name], r["per_pair"][name]):
                    bad.append(f"{r['detector']} {name}")
            r["per_pair"][NEW] = s["per_pair"][NEW]
        notes.append(f"{seq} {budget} {est}: `{NEW}` joined from its supplement run; the supplement's "
                     f"`spread` and `pixer` rows equal the cell's case by case"
                     + ("." if not bad else f" except {', '.join(bad)} (**not deterministic**)."))
        return rows
    # by construction: every frame's target n ≥ H·W / 1024 → the 32-px grid, spread's indices
    shape = _shape(rows[0]["path"])
    bound = shape[0] * shape[1] / 1024.0
    low = min(min(r["per_pair"]["spread"]["keypoints"]) for r in rows)
    if low >= bound:
        for r in rows:
            r["per_pair"][NEW] = r["per_pair"]["spread"]
        notes.append(f"{seq} {budget} {est}: `{NEW}` = `spread` by construction (every frame's target "
                     f"n ≥ {low} ≥ H·W/1024 = {bound:.1f} on {shape[1]}×{shape[0]}); no supplement run.")
    else:
        notes.append(f"{seq} {budget} {est}: no `{NEW}` rows (its supplement was not run and some frame "
                     f"has n = {low} < H·W/1024 = {bound:.1f}).")
    return rows


def count_rows(root: Path) -> Dict[str, Optional[Tuple[int, int]]]:
    """Candidate → (rows within the no-harm bar, rows) from ``results/count_default`` (None:
    not run for that candidate)."""
    base = root.parent / "count_default"
    out: Dict[str, Optional[Tuple[int, int]]] = {c: None for c in CANDIDATES}
    files = sorted(base.glob("*/seeds.json"))
    if not files:
        return out
    for cand, variant in COUNT_ROWS.items():
        ok = n = 0
        for f in files:
            runs = {(r["detector"], r["variant"]): r["seeds"] for r in json.loads(f.read_text())}
            for det in dict.fromkeys(d for d, _ in runs):
                if (det, variant) in runs and (det, "baseline") in runs:
                    n += 1
                    ok += count_row_ok(runs[(det, "baseline")], runs[(det, variant)])
        out[cand] = (ok, n) if n else None
    return out


def costs(root: Path) -> Dict[str, float]:
    path = root / "cost.json"
    return json.loads(path.read_text())["ms_per_frame_median"] if path.is_file() else {}


def equal_cases(rows: List[Dict[str, Any]], a: str, b: str) -> bool:
    """Whether selections ``a`` and ``b`` have equal errors on every case of ``rows``."""
    return all(a in r["per_pair"] and b in r["per_pair"] and r["per_pair"][a]["error"] == r["per_pair"][b]["error"]
               for r in rows)


def compare(root: Path, budget: str, est: str, n_boot: int, counts: Dict[str, Optional[Tuple[int, int]]],
            cost: Dict[str, float], notes: List[str]) -> Dict[str, Any]:
    train = {s: load_cell(root, s, budget, est, notes) for s in TRAINING}
    dev = {s: load_cell(root, s, budget, est, notes) for s in DEV}
    missing = [s for s, r in {**train, **dev}.items() if r is None]
    if missing:
        return {"missing": missing}
    train_rows = [r for rows in train.values() for r in rows]
    all_rows = train_rows + [r for rows in dev.values() for r in rows]
    if not all(NEW in r["per_pair"] for r in all_rows):  # a candidate is measured on every row or on none
        for r in all_rows:
            r["per_pair"].pop(NEW, None)
    vs_spread = paired_vs(train_rows, reference="spread", n_boot=n_boot)
    score = {c: (0.0 if c == "spread" else vs_spread[c]["log_error_diff"]["mean"]) for c in CONTROLS}
    best = best_control(score)
    pooled = paired_vs(all_rows, reference=best, n_boot=n_boot)
    per_dev = {s: paired_vs(rows, reference=best, n_boot=n_boot) for s, rows in dev.items()}
    bare = paired_vs(all_rows, reference="spread", n_boot=n_boot)["bare"]
    out: Dict[str, Any] = {"best_control": best, "control_scores_on_training": score,
                           "bare_vs_spread": bare["log_error_diff"], "candidates": {},
                           # wrap()'s default (the 32-px spread) against this cell's control
                           "default_vs_control": ({"mean": 0.0, "interval": [0.0, 0.0]} if best == "spread"
                                                  else pooled["spread"]["log_error_diff"])}
    present = [c for c in CANDIDATES if all(c in r["per_pair"] for r in all_rows)]
    evidence = {}
    for cand in present:
        p = pooled[cand]
        cr = counts.get(cand)
        out["candidates"][cand] = {
            "learned": cand in LEARNED, "pooled": p["log_error_diff"],
            "fail": {k: v for k, v in p["failure_diffs"].items()}, "power": p["power"],
            "cases": p["cases"], "clusters": p["clusters"], "reference_fail_rate": p["reference_failure_rate"],
            "dev": {s: per_dev[s][cand]["log_error_diff"] for s in DEV},
            "count_rows": None if cr is None else {"within": cr[0], "rows": cr[1]}}
        evidence[cand] = Evidence(p["log_error_diff"], out["candidates"][cand]["dev"],
                                  None if cr is None else cr[0] == cr[1])
    decision = choose(best, evidence, cost)
    out["rule_choice"], out["rule_top"], out["rule_reason"] = decision.choice, decision.top, decision.reason
    out["new_equals_choice"] = equal_cases(all_rows, NEW, decision.choice) if NEW in present else False
    # every candidate against this cell's choice, for the one-default step (DECLARED_46.md step 5)
    ref = decision.choice
    vc = pooled if ref == best else paired_vs(all_rows, reference=ref, n_boot=n_boot)
    vd = per_dev if ref == best else {s: paired_vs(rows, reference=ref, n_boot=n_boot) for s, rows in dev.items()}
    out["vs_choice"] = {c: {"pooled": vc[c]["log_error_diff"], "dev": {s: vd[s][c]["log_error_diff"] for s in DEV}}
                        for c in present if c != ref}
    out["absent_candidates"] = [c for c in CANDIDATES if c not in present]
    return out


def fmt(stat: Dict[str, Any]) -> str:
    lo, hi = stat["interval"]
    return f"{stat['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def fail_fmt(d: Dict[str, Any]) -> str:
    lo, hi = d["interval"]
    return f"{100 * d['diff']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def _resolves(c: Dict[str, Any]) -> str:
    rel = c["power"]["relative"]
    return "—" if rel != rel or rel == float("inf") else f"≥ {100 * rel:.0f} %"


def report(results: Dict[str, Dict[str, Any]], sentence: str, notes: List[str], cost: Dict[str, float],
           counts: Dict[str, Optional[Tuple[int, int]]]) -> str:
    lines = ["# pose-quality at every budget: the declared comparison (issues #40, #46)", "",
             "Command: `bash experiments/run_budgets.sh && python experiments/budgets_report.py`. "
             "Primary statistic: mean per-case Δ log(error + 0.5°) of the candidate minus the **best "
             "no-learning control** C (chosen on the training sequences at that budget and estimator), "
             "negative = better, 95 % cluster bootstrap over frame pairs; pooled over training (KITTI 06, "
             "KITTI 01, 7-Scenes) + dev (KITTI 00, desk). Fail Δ in points at 10°; *resolves*: the "
             "smallest failure reduction at 10° relative to C's rate the pooled run detects "
             "(80 % power, two-sided 5 %). The rule (DECLARED_46.md, `pixer_cv.eval.budget_rule`): the "
             "lowest pooled candidate is the choice only if it is below C, no dev row is worse than C "
             "beyond its interval and its count rows are within the no-harm bar, else C (no "
             "fall-through); overlapping intervals → the cheaper by measured ms a frame.", ""]
    if cost:
        lines += ["Measured cost (`cost.json`, `python experiments/selection_cost.py`, wrapped ORB 2000 on "
                  "KITTI 06, ms a frame, median): " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(cost.items(), key=lambda kv: kv[1])) + ".", ""]
    cr = "; ".join(f"{c}: {v[0]} of {v[1]} within the bar" if v else f"{c}: not run" for c, v in counts.items())
    lines += [f"Count rows (`results/count_default`, {', '.join(f'{c} ← its `{v}` rows' for c, v in COUNT_ROWS.items())}): {cr}.", ""]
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
            lines.append(
                f"| {cand} | {'yes' if c['learned'] else 'no'} | {fmt(c['pooled'])} | {fmt(c['dev']['kitti'])} | "
                f"{fmt(c['dev']['desk'])} | {fail_fmt(c['fail']['5'])} | {fail_fmt(c['fail']['10'])} | "
                f"{fail_fmt(c['fail']['20'])} | {100 * c['reference_fail_rate']:.1f} | "
                f"{_resolves(c)} | {c['cases']} / {c['clusters']} |")
        if res["absent_candidates"]:
            lines += ["", f"Not measured in this cell: {', '.join(res['absent_candidates'])}."]
        lines += ["", f"Rule's choice: **{res['rule_choice']}** — {res['rule_reason']}. "
                  f"`{NEW}` equals it on every case: {'yes' if res['new_equals_choice'] else 'no'}."]
        if NEW in res["vs_choice"]:
            v = res["vs_choice"][NEW]
            lines += [f"`{NEW}` vs the choice (step 5): pooled {fmt(v['pooled'])}; KITTI 00 {fmt(v['dev']['kitti'])}; "
                      f"desk {fmt(v['dev']['desk'])}."]
        lines += [""]
    lines += ["## One default", "", sentence, ""]
    if notes:
        lines += ["## Notes on the rows", ""] + [f"- {n}" for n in dict.fromkeys(notes)] + [""]
    return "\n".join(lines) + "\n"


def readme(results: Dict[str, Dict[str, Any]], sentence: str) -> str:
    """The README's table: per budget × estimator, the best no-learning control, wrap()'s
    default (``autogrid32``) and PIXER (``pixer``) against it, the power line, the rule's choice."""
    lines = ["| keypoints | estimator | best no-learning control | default `wrap()` (`spread`) vs it: Δ log error [95 % CI] | `autogrid32` vs it | `policy=\"pixer\"` vs it | PIXER fail Δ 10° (points) | resolves | rule's choice |",
             "|---|---|---|---|---|---|---|---|---|"]
    for key, res in results.items():
        budget, est = key.split("/")
        if "missing" in res:
            lines.append(f"| {budget} | {est} | not run | | | | | | |")
            continue
        new, pix = res["candidates"].get(NEW), res["candidates"]["pixer"]
        dflt = "0 (it is the control)" if res["best_control"] == "spread" else fmt(res["default_vs_control"])
        lines.append(f"| {budget} | {est} | {res['best_control']} | {dflt} | {fmt(new['pooled']) if new else 'not measured'} | "
                     f"{fmt(pix['pooled'])} | {fail_fmt(pix['fail']['10'])} | {_resolves(pix)} | {res['rule_choice']} |")
    done = sum(1 for r in results.values() if "missing" not in r)
    lines += ["", f"Pooled over 3 training and 2 dev sequences, all detectors, 3 seeds; {done} of "
              f"{len(results)} budget × estimator cells run. Negative = better poses than the control. "
              f"{sentence} `python experiments/budgets_report.py` (results/pose_quality_budgets/report.md)."]
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=str(ROOT / "results" / "pose_quality_budgets"))
    ap.add_argument("--n-boot", type=int, default=2000)
    args = ap.parse_args(argv)
    root = Path(args.root)
    notes: List[str] = []
    counts, cost = count_rows(root), costs(root)
    results = {f"{b}/{e}": compare(root, b, e, args.n_boot, counts, cost, notes) for b in BUDGETS for e in ESTIMATORS}
    run = {k: r for k, r in results.items() if "missing" not in r}
    versus = {c: {k: Evidence(r["vs_choice"][c]["pooled"], r["vs_choice"][c]["dev"])
                  for k, r in run.items() if c in r["vs_choice"]} for c in CANDIDATES}
    policy, sentence = one_default({k: r["rule_choice"] for k, r in run.items()}, versus, cost)
    summary = {"cells": results, "one_default": policy, "one_default_sentence": sentence, "notes": notes,
               "count_rows": {c: (None if v is None else {"within": v[0], "rows": v[1]}) for c, v in counts.items()},
               "cost_ms": cost}
    (root / "choice.json").write_text(json.dumps(summary, indent=1) + "\n")
    text = report(results, sentence, notes, cost, counts)
    (root / "report.md").write_text(text)
    (root / "readme.md").write_text(readme(results, sentence))
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
