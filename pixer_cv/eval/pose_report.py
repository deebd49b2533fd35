"""The Markdown table and the error-CDF plot of ``pixer-cv pose-quality`` (one job each)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Sequence, Union

import numpy as np

from .pose_stats import FAILURE_DEG


def _interval(value: float, lo: float, hi: float, scale: float = 100.0, fmt: str = "+.1f") -> str:
    return f"{scale * value:{fmt}} [{scale * lo:{fmt}}, {scale * hi:{fmt}}]"


def _vs(entry: Dict[str, Any]) -> str:
    lo, hi = entry["interval"]
    st = entry["sign_test"]
    return f"{_interval(entry['failure_diff'], lo, hi)} | {st['wins']}/{st['losses']} p={st['p']:.2g}"


def _log(entry: Dict[str, Any]) -> str:
    d = entry["log_error_diff"]
    return _interval(d["mean"], *d["interval"], scale=1.0, fmt="+.3f")


def power_line(entry: Dict[str, Any]) -> str:
    """"≥ X %": the smallest failure reduction (relative to the reference's rate) the run
    resolves with 80 % power at two-sided 5 % ("—" when it cannot say: the reference never
    fails, or fewer than 2 pairs)."""
    rel = entry["power"]["relative"]
    return f"≥ {100 * rel:.0f} %" if np.isfinite(rel) else "—"


def markdown(rows: Sequence[Dict[str, Any]], pooled: Dict[str, Any], meta: Dict[str, Any]) -> str:
    """Per row (sequence × detector) and pooled: each selection's keypoints, median / p90 pose
    error, AUC@5/10/20, failure rate, and against ``spread`` the primary statistic (mean Δ
    log(error + 0.5°), 95 % cluster-bootstrap interval), the failure-rate differences (points)
    and the sign test over frame pairs; the pooled table adds 5/20° and the power line. The
    pooled "all" rows are printed only when there is more than one sequence (with one they
    are the sequence's rows)."""
    pairs = f"pairs by GT baseline ≥ {meta['min_baseline']:g}" if meta.get("min_baseline") else f"steps {meta['steps']}"
    lines = [
        f"Two-view pose quality: policy `{meta['policy']}`, candidates {meta['candidates'] or 'none'}; "
        f"{pairs}, frames {meta['frames'] or 'all'}, {meta['seeds']} seeds, matcher "
        f"`{meta['matcher']}`, estimator `{meta['estimator']}`. Pose error = max(rotation, "
        f"translation-direction error); failure = no pose or error > {FAILURE_DEG:g}°. "
        "Δ log err (the primary statistic) = mean of log(error + 0.5°) minus `spread`'s; Δ fail = "
        "failure rate minus `spread`'s, in points; each with its 95 % cluster-bootstrap interval "
        "(frame pairs resampled); W/L: frame pairs where the selection's median error (mean over the "
        "pair's rows) is below / above `spread`'s; resolves: the smallest failure reduction, relative "
        "to `spread`'s rate, this run detects (80 % power, two-sided 5 %).",
        "",
        "| sequence | detector | selection | KP | median ° | p90 ° | AUC@5 | AUC@10 | AUC@20 | fail % | Δ log err vs spread | Δ fail vs spread | W/L sign test |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for name in r["selections"]:
            s = r["summary"][name]
            e = r["vs_spread"].get(name)
            vs = f"{_log(e)} | {_vs(e)}" if e is not None else "— | — | —"
            a = s["auc"]
            lines.append(f"| {r['sequence']} | {r['detector']} | {name} | {s['keypoints_mean']:.0f} | "
                         f"{s['median_deg']:.2f} | {s['p90_deg']:.2f} | {a['5']:.3f} | {a['10']:.3f} | "
                         f"{a['20']:.3f} | {100 * s['failure_rate']:.1f} | {vs} |")
    lines += ["", "Pooled over detectors (per sequence) and over everything:", "",
              "| pooled | selection | cases | pairs | fail % | spread fail % | Δ log err vs spread | "
              "Δ fail@5 | Δ fail@10 | Δ fail@20 | resolves | W/L sign test |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups: List[tuple] = list(pooled["by_sequence"].items())
    if len(groups) > 1:
        groups.append(("all", pooled["all"]))
    for label, group in groups:
        for name, e in group.items():
            at = [_interval(d["diff"], *d["interval"]) for d in e["failure_diffs"].values()]
            st = e["sign_test"]
            lines.append(f"| {label} | {name} | {e['cases']} | {e['clusters']} | {100 * e['failure_rate']:.1f} | "
                         f"{100 * e['reference_failure_rate']:.1f} | {_log(e)} | {' | '.join(at)} | "
                         f"{power_line(e)} | {st['wins']}/{st['losses']} p={st['p']:.2g} |")
    return "\n".join(lines) + "\n"


def cdf_plot(rows: Sequence[Dict[str, Any]], path: Union[str, Path], max_deg: float = 30.0) -> bool:
    """Cumulative distribution of translation-direction errors per selection, one panel per
    sequence (pooled over its detectors and seeds). False when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    seqs: Dict[str, List[Dict[str, Any]]] = {}
    for r in rows:
        seqs.setdefault(r["sequence"], []).append(r)
    fig, axes = plt.subplots(1, len(seqs), figsize=(5.5 * len(seqs), 4), squeeze=False)
    for ax, (name, rs) in zip(axes[0], seqs.items()):
        for sel in rs[0]["selections"]:
            e = np.sort(np.concatenate([np.ravel(r["per_pair"][sel]["direction"]) for r in rs]))
            ax.step(e, np.arange(1, len(e) + 1) / len(e), where="post", label=sel)
        ax.axvline(FAILURE_DEG, color="grey", lw=0.8, ls="--")
        ax.set_xlim(0, max_deg)
        ax.set_xlabel("translation-direction error (°)")
        ax.set_ylabel("fraction of pairs × detectors × seeds")
        ax.set_title(f"{name} ({len(rs)} detectors)")
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
    return True
