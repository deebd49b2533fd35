"""The table of ``experiments/calibration_halves.py`` (issue #28) against its acceptance.

    .venv/bin/python experiments/calibration_report.py [--out results/calibration]

Reads ``<out>/<seq>/match_quality_*/match_quality.json``, ``table_*/table.csv`` and
``model_card.json``; writes ``<out>/report.md`` and prints it.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

DETECTORS = ("ORB", "SIFT", "BRISK", "FAST", "GFTT")


def _mq(path: Path):
    f = path / "match_quality.json"
    return json.loads(f.read_text())["results"] if f.is_file() else None


def _table(path: Path):
    f = path / "table.csv"
    if not f.is_file():
        return None
    rows = {}
    for r in csv.DictReader(f.open()):
        rows[(r["detector"], r["variant"])] = r
    return rows


def _c(res, det, sel):
    try:
        return float(res[det][sel]["correct_per_pair"])
    except (KeyError, TypeError):
        return float("nan")


def section(name: str, root: Path) -> list:
    out = [f"## {name}", ""]
    card_path = root / "model_card.json"
    if card_path.is_file():
        card = json.loads(card_path.read_text())
        labels = card["labels"]
        first = next(iter(labels.values()))
        out += [f"Calibrated on frames {card['footage']['frame_range'][0]}–{card['footage']['frame_range'][1] - 1} "
                f"(intrinsics: {card['footage']['intrinsics']}; offsets {first['offsets']} frames, "
                f"{card['labels_total']['labelled']} labelled candidates of {', '.join(labels)}, positive rate "
                f"{card['labels_total']['positive_rate']:.3f}); {card['steps']} steps; labels "
                f"{card['labels_wall_s']:.0f} s, features {card['prepare_wall_s']:.0f} s, training "
                f"{card['train_wall_s']:.0f} s, total {card['wall_s']:.0f} s. Held-out label AUC "
                f"{card['held_out']['auc']:.3f} (held-in {card['held_in']['auc']:.3f}; a position-only table "
                f"on the same split {card['held_out_position_table_auc']:.3f}).", ""]
    cal, unc, pos = (_mq(root / f"match_quality_{k}") for k in ("calibrated", "uncalibrated", "position_only"))
    if cal is not None:
        out += ["GT-correct matches per pair on the second half (`pixer-cv match-quality`, Sampson < 1 px; "
                "every selection returns the bare count from the same candidates):", "",
                "| detector | bare | uncalibrated default | spread | position-prior | position-only weights | "
                "**calibrated** | cal / spread | cal / uncal | cal / prior |", "|---|---|---|---|---|---|---|---|---|---|"]
        n_spread = n_unc = n_prior = 0
        for d in DETECTORS:
            c, s, p = _c(cal, d, "pixer"), _c(cal, d, "spread"), _c(cal, d, "position-prior")
            u, po = _c(unc, d, "pixer"), _c(pos, d, "pixer")
            n_spread += c >= 1.05 * s
            n_unc += c >= u
            n_prior += c >= p
            out.append(f"| {d} | {_c(cal, d, 'all'):.1f} | {u:.1f} | {s:.1f} | {p:.1f} | {po:.1f} | **{c:.1f}** | "
                       f"{c / s:.3f} | {c / u:.3f} | {c / p:.3f} |")
        out += ["", f"Acceptance: calibrated ≥ 1.05 × spread for **{n_spread}/5** (needs ≥ 4), ≥ the uncalibrated "
                f"default for **{n_unc}/5** (needs 5); ≥ position-prior for {n_prior}/5.", ""]
    tc, tu, tp = (_table(root / f"table_{k}") for k in ("calibrated", "uncalibrated", "position_only"))
    if tc is not None:
        out += ["VO on the second half (`pixer-cv table`, matching front-end, USAC, median of 5 seeds; "
                "ATE RMSE m / RPE rot deg):", "",
                "| detector | bare | uncalibrated default | spread | position-only weights | **calibrated** | "
                "cal / bare ATE | cal / bare RPE | cal ≤ uncal ATE |", "|---|---|---|---|---|---|---|---|---|"]
        ok_bare = ok_unc = 0
        for d in DETECTORS:
            b, c, s = tc.get((d, "baseline")), tc.get((d, "pixer")), tc.get((d, "spread"))
            u = tu.get((d, "pixer")) if tu else None
            p = tp.get((d, "pixer")) if tp else None
            if b is None or c is None:
                continue
            f = lambda r: "–" if r is None else f"{float(r['rmse_m']):.3f} / {float(r['rpe_rot_deg']):.3f}"  # noqa: E731
            ra = float(c["rmse_m"]) / float(b["rmse_m"])
            rr = float(c["rpe_rot_deg"]) / float(b["rpe_rot_deg"])
            le = u is not None and float(c["rmse_m"]) <= float(u["rmse_m"])
            ok_bare += ra <= 1.10 and rr <= 1.05
            ok_unc += le
            out.append(f"| {d} | {f(b)} | {f(u)} | {f(s)} | {f(p)} | **{f(c)}** | {ra:.3f} | {rr:.3f} | "
                       f"{'yes' if le else 'no'} |")
        out += ["", f"Acceptance: no worse than bare (ATE ≤ 1.10 ×, RPE rot ≤ 1.05 ×) in **{ok_bare}/5** rows "
                f"(needs 5); ATE ≤ the uncalibrated default in **{ok_unc}/5** (needs ≥ 4).", ""]
    return out


def summary(root: Path) -> list:
    """One compact table: calibrated / control ratios of GT-correct matches per pair."""
    out = ["| second half of | detector | calibrated / `spread` | / position-prior (same labels) | / uncalibrated default |",
           "|---|---|---|---|---|"]
    for name, title in (("kitti", "KITTI 00"), ("desk", "desk")):
        cal, unc = _mq(root / name / "match_quality_calibrated"), _mq(root / name / "match_quality_uncalibrated")
        if cal is None:
            continue
        for d in DETECTORS:
            c = _c(cal, d, "pixer")
            out.append(f"| {title} | {d} | {c / _c(cal, d, 'spread'):.3f} | {c / _c(cal, d, 'position-prior'):.3f} | "
                       f"{c / _c(unc, d, 'pixer'):.3f} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/calibration")
    args = ap.parse_args(argv)
    root = Path(args.out)
    lines = ["# Calibration on the first half, measured on the second (issue #28)", "",
             "Commands: `.venv/bin/python experiments/calibration_halves.py` then "
             "`.venv/bin/python experiments/calibration_report.py` (2-core CPU).", ""]
    for name, title in (("kitti", "KITTI 00 (frames 0–99 → 100–199)"), ("desk", "Checkerboard desk (frames 0–367 → 368–735)")):
        if (root / name).is_dir():
            lines += section(title, root / name)
    text = "\n".join(lines) + "\n"
    (root / "report.md").write_text(text)
    (root / "summary.md").write_text("\n".join(summary(root)) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
