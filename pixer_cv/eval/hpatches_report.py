"""The Markdown report and the MMA-vs-threshold plots of ``pixer-cv hpatches`` (one job each)."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Union

from .hpatches import MATCHER_TEXT, MMA_PX, PIXEL_CONVENTION, RANSAC_PX
from .hpatches_stats import MIN_CLUSTERS, PAIRED_PX, REFERENCE


def _ci(e: Dict[str, Any], scale: float = 100.0) -> str:
    """``"+2.1 [-0.4, +4.5]"``; ``"+2.1 [n/a (2 sequences)]"`` where the JSON has no interval."""
    if e["interval"] is None:
        k = e["clusters"]
        return f"{scale * e['diff']:+.1f} [n/a ({k} sequence{'' if k == 1 else 's'})]"
    lo, hi = e["interval"]
    return f"{scale * e['diff']:+.1f} [{scale * lo:+.1f}, {scale * hi:+.1f}]"


def found_text(meta: Dict[str, Any]) -> str:
    """What a run found of what ``--sequences`` asked for (:func:`~pixer_cv.eval.hpatches.coverage`),
    e.g. ``"3 found; kinds found: viewpoint; requested but absent: illumination; no sequence
    starts with 'i_'"``."""
    parts = [f"{meta['n_sequences']} found", f"kinds found: {', '.join(meta['kinds_found'])}"]
    if meta["kinds_absent"]:
        parts.append(f"requested but absent: {', '.join(meta['kinds_absent'])}")
    if meta["prefixes_absent"]:
        parts.append(f"no sequence starts with {' or '.join(repr(p) for p in meta['prefixes_absent'])}")
    return "; ".join(parts)


def markdown(agg: Dict[str, Any], meta: Dict[str, Any]) -> str:
    """Pooled per group × detector (and over detectors) × matcher × selection, then MMA@3 per
    sequence. Differences vs ``spread`` are in points (×100) with their 95 % interval."""
    matchers = meta["matchers"]
    lines = [
        f"HPatches: policy `{meta['policy']}`, detectors {', '.join(meta['detectors'])}, sequences "
        f"{meta['sequences']} ({found_text(meta)}), "
        f"{'the first ' + str(meta['max_pairs']) if meta['max_pairs'] else 'all'} pairs 1->k of each. "
        f"Matchers: " + "; ".join(f"`{m}` = {MATCHER_TEXT[m]}" for m in matchers) + ". "
        f"{PIXEL_CONVENTION}. MMA@t: fraction of matches within t px of the true warp (a pair "
        f"weighs the same whatever its matches); H@t: fraction of pairs whose mean corner error "
        f"(RANSAC {RANSAC_PX:g} px) is <= t; AUC@t: area under the pairs' cumulative corner-error curve "
        f"(no estimate = inf) from 0 to t px, divided by t (LightGlue's homography AUC; images at "
        f"full resolution); rep: symmetric repeatability at {meta['eps']:g} px over the "
        f"overlap. Δ vs `{REFERENCE}`: mean per-pair difference, in points, 95 % cluster-bootstrap "
        f"interval over sequences (MMA and H at {PAIRED_PX} px), only with >= {MIN_CLUSTERS} sequences "
        f"(else n/a and the count).",
        "",
    ]
    head = ("| group | detector | matcher | selection | sequences | pairs | KP | matches | MMA@1 | MMA@3 | MMA@5 | MMA@10 "
            "| H@1 | H@3 | H@5 | AUC@1 | AUC@3 | AUC@5 | rep | Δ MMA@3 | Δ H@3 | Δ rep |")
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for group, by_det in agg["summary"].items():
        for det, by_m in by_det.items():
            for m in matchers:
                for sel, s in by_m[m].items():
                    e = agg["vs_spread"][group][det][m].get(sel)
                    vs = (f"{_ci(e['mma'])} | {_ci(e['homography'])} | {_ci(e['repeatability'])}"
                          if e else "— | — | —")
                    a, h, u = s["mma"], s["homography"], s["homography_auc"]
                    lines.append(f"| {group} | {det} | {m} | {sel} | {s['sequences']} | {s['pairs']} | "
                                 f"{s['keypoints']:.0f} | "
                                 f"{s['matches']:.0f} | {a['1']:.3f} | {a['3']:.3f} | {a['5']:.3f} | "
                                 f"{a['10']:.3f} | {h['1']:.3f} | {h['3']:.3f} | {h['5']:.3f} | "
                                 f"{u['1']:.3f} | {u['3']:.3f} | {u['5']:.3f} | "
                                 f"{s['repeatability']:.3f} | {vs} |")
    sels = list(next(iter(next(iter(agg["summary"].values())).values()))[matchers[0]])
    lines += ["", "MMA@3 per sequence:", "",
              "| sequence | detector | matcher | " + " | ".join(sels) + " |",
              "|" + "---|" * (3 + len(sels))]
    for seq, by_det in agg["by_sequence"].items():
        for det, by_m in by_det.items():
            for m in matchers:
                lines.append(f"| {seq} | {det} | {m} | "
                             + " | ".join(f"{by_m[m][s]['mma']['3']:.3f}" for s in sels) + " |")
    return "\n".join(lines) + "\n"


def mma_plots(agg: Dict[str, Any], folder: Union[str, Path]) -> List[Path]:
    """``mma_<detector>.png`` in ``folder`` for every detector (and ``mma_all.png`` pooled, with
    more than one detector): MMA
    vs threshold, one panel per group, a colour per selection, a line style per matcher.
    Returns the paths written; [] when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    groups = list(agg["summary"])
    dets = list(dict.fromkeys(d for g in groups for d in agg["summary"][g]))
    styles = ("-", "--", ":", "-.")
    written = []
    for det in dets:
        fig, axes = plt.subplots(1, len(groups), figsize=(4.5 * len(groups), 3.8), squeeze=False)
        for ax, group in zip(axes[0], groups):
            for j, (m, by_sel) in enumerate(agg["summary"][group].get(det, {}).items()):
                for i, (sel, s) in enumerate(by_sel.items()):
                    ax.plot(MMA_PX, [s["mma"][f"{t:g}"] for t in MMA_PX], styles[j % len(styles)],
                            color=f"C{i}", label=f"{sel} ({m})")
            ax.set_xlabel("threshold (px)")
            ax.set_ylabel("MMA")
            ax.set_ylim(0, 1)
            ax.set_title(f"{det}: {group}")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        path = Path(folder) / f"mma_{det}.png"
        fig.savefig(str(path), dpi=100)
        plt.close(fig)
        written.append(path)
    return written
