"""``pose-quality``: two-view relative pose of equal-count keypoint selections, pair by pair,
against ground truth — what a frame-to-frame VO feels, without the trajectory's chaos (issue #34).

For every pair (i, i + step) of a posed sequence and every selection, the selected keypoints
of both frames are matched with the VO front-end's matcher (cross-check or ratio test) and the
relative pose is estimated by the VO's own pose core (:func:`pixer_cv.eval.core.estimate_relative_pose`,
the same estimator default, threshold and seeds as ``pixer-cv vo``). Errors and the failure rule:
:mod:`pixer_cv.eval.pose_stats`.

Selections, all drawn from the same over-detected candidates at the same count (the first
PIXER choice's target, the bare count for the count-preserving default):

* ``bare`` — the bare detector's own output (its own count, no over-detection);
* each PIXER choice (:class:`Choice`: ``pixer`` = the policy, ``auto`` by default; more with
  ``--candidate``: another policy or a calibrated model);
* the no-learning controls (:data:`DEFAULT_CONTROLS`, :mod:`pixer_cv.eval.controls`): ``spread``
  (the detector's response over the 32-px grid, the reference), ``random``, ``ssc`` (suppression
  via square covering) and ``quadtree`` (ORB-SLAM's distribution);
* ``position-prior`` (with a :class:`~pixer_cv.eval.position_prior.PositionPrior`).

Pairs: (i, i + step) for every ``stride``-th i, or — with ``min_baseline`` > 0 — for every
``stride``-th i the first later frame at least that ground-truth baseline away
(:func:`pixer_cv.eval.match_quality.pairs_by_baseline`). The estimator defaults to ``pixer-cv
vo``'s (:data:`pixer_cv.eval.core.DEFAULT_ESTIMATOR`, plain ``cv2.RANSAC``).

Seeds: seed 0 is OpenCV's plain run, seeds ≥ 1 shuffle the correspondences as the VO does
(:func:`pixer_cv.eval.core.frame_seed` of the pair's second frame); matching is done once.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..overdetect import OverDetector
from ..policies import Policy
from ..protocols import Describer
from .controls import SELECTORS, select
from .core import DEFAULT_ESTIMATOR, ESTIMATORS, MATCHERS, estimate_relative_pose, frame_seed
from .frame_cache import FrameCache
from .match_quality import pairs_by_baseline
from .matching import crosscheck_best_n, ratio_test_match
from .pose_stats import (AUC_DEG, FAILURE_DEG, NO_POSE_DEG, cluster_bootstrap, direction_error_deg,
                         gt_relative_pose, log_error, resolvable_reduction, rotation_error_deg,
                         sign_test, summarise)

if TYPE_CHECKING:  # annotations only
    from ..data.sequences import Sequence as ImageSequence
    from ..runtime.pixer import Pixer
    from .position_prior import PositionPrior

DEFAULT_CONTROLS = ("spread", "random", "ssc", "quadtree")
"""The controls a run measures by default (``position-prior`` too when a prior is given)."""

REFERENCE = "spread"
"""The selection every other one is paired against (always among the controls)."""

POINT_CONTROLS = ("random", "response", "spread", "ssc", "quadtree")
"""Controls that read only points and responses (what ``controls`` may name)."""


@dataclass(frozen=True)
class Choice:
    """A PIXER selection to measure: its name in the tables, its policy and its model."""

    name: str
    policy: Policy
    pixer: "Pixer"


@dataclass(frozen=True)
class PoseQualityConfig:
    """Settings of a pose-quality run (validated here).

    Attributes:
        step: pairs are (i, i + step).
        seeds: RANSAC seeds per pair (0 … seeds − 1).
        matcher: ``"crosscheck"`` (cross-checked matches, the ``best_n`` smallest distances;
            0 = all) or ``"ratio"`` (Lowe's test at ``ratio``).
        estimator / prob / threshold_px / min_inliers: the pose core's (:class:`~pixer_cv.eval.core.VOConfig`).
        coverage_cell: cell size (px) of the inlier coverage.
        failure_deg: the failure threshold (:data:`~pixer_cv.eval.pose_stats.FAILURE_DEG`).
        stride: every ``stride``-th frame starts a pair.
        min_baseline: > 0: pairs by ground-truth baseline (GT units; ``step`` must stay 1),
            the first later frame at least this far within ``max_gap`` frames.
        controls: the no-learning selections measured (:data:`POINT_CONTROLS`; must include
            :data:`REFERENCE`).
    """

    step: int = 1
    seeds: int = 3
    matcher: str = "crosscheck"
    estimator: str = DEFAULT_ESTIMATOR
    ratio: float = 0.8
    prob: float = 0.999
    threshold_px: float = 1.0
    min_inliers: int = 5
    coverage_cell: int = 64
    failure_deg: float = FAILURE_DEG
    stride: int = 1
    best_n: int = 0
    min_baseline: float = 0.0
    max_gap: int = 30
    controls: Tuple[str, ...] = DEFAULT_CONTROLS

    def __post_init__(self) -> None:
        object.__setattr__(self, "controls", tuple(str(c).strip().lower() for c in self.controls))
        bad = [c for c in self.controls if c not in POINT_CONTROLS or c not in SELECTORS]
        if bad or REFERENCE not in self.controls or len(set(self.controls)) != len(self.controls):
            raise ValueError(f"controls must be distinct names from {POINT_CONTROLS} including "
                             f"{REFERENCE!r}, got {list(self.controls)}")
        if not float(self.min_baseline) >= 0.0 or int(self.max_gap) < 1:
            raise ValueError(f"min_baseline must be >= 0 and max_gap >= 1, got {self.min_baseline}, {self.max_gap}")
        if float(self.min_baseline) > 0 and int(self.step) != 1:
            raise ValueError("pairs come from a step or from a baseline: give step or min_baseline, not both")
        if int(self.best_n) < 0 or (self.matcher == "ratio" and int(self.best_n) != 0):
            raise ValueError("best_n must be >= 0, and is only used by the crosscheck matcher")
        if int(self.step) < 1 or int(self.seeds) < 1 or int(self.stride) < 1:
            raise ValueError(f"step, seeds and stride must be >= 1, got {self.step}, {self.seeds}, {self.stride}")
        if self.matcher not in MATCHERS:
            raise ValueError(f"unknown matcher {self.matcher!r}; choose from {MATCHERS}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.estimator!r}; choose from {ESTIMATORS}")
        if int(self.min_inliers) < 5 or float(self.threshold_px) <= 0 or int(self.coverage_cell) < 1:
            raise ValueError("min_inliers must be >= 5, threshold_px > 0, coverage_cell >= 1")
        if not 0.0 < float(self.failure_deg) < 180.0:
            raise ValueError(f"failure_deg must be in (0, 180), got {self.failure_deg}")

    def pairs(self, n_frames: int) -> List[Tuple[int, int]]:
        """(i, i + step) for i = 0, stride, 2·stride, … while i + step < ``n_frames``."""
        return [(i, i + int(self.step)) for i in range(0, int(n_frames) - int(self.step), int(self.stride))]

    def pairs_of(self, sequence: "ImageSequence") -> List[Tuple[int, int]]:
        """The pairs of ``sequence``: :meth:`pairs` by step, or by baseline when ``min_baseline`` > 0."""
        if float(self.min_baseline) > 0:
            return pairs_by_baseline(sequence.centres, float(self.min_baseline), int(self.stride), int(self.max_gap))
        return self.pairs(len(sequence))


Selected = Tuple[np.ndarray, Optional[np.ndarray]]
"""(points (k, 2) float64, descriptors (k, D) or None) of one selection on one frame."""


def _points(kps: Sequence[cv2.KeyPoint]) -> np.ndarray:
    if not len(kps):
        return np.zeros((0, 2))
    return cv2.KeyPoint_convert(list(kps)).reshape(-1, 2).astype(np.float64)


def candidate_source(detector: Describer, choices: Sequence[Choice]) -> OverDetector:
    """The over-detector every selection draws from: the first choice's pool (every choice
    must over-detect alike, so that all draw from the same candidates). Build it once per
    sequence: its private twin is made (and verified) on its first call."""
    first = choices[0].policy
    factor, widen = first.over_detection(), first.widens()
    for c in choices[1:]:
        if c.policy.over_detection() != factor or c.policy.widens() != widen:
            raise ValueError(f"choice {c.name!r} over-detects differently from {choices[0].name!r}: "
                             "every selection must draw from the same candidates")
    return OverDetector(detector, factor, widen)


def frame_selections(detector: Describer, image: np.ndarray, choices: Sequence[Choice],
                     rng: np.random.Generator, prior: Optional["PositionPrior"] = None,
                     cell: int = 32, over: Optional[OverDetector] = None,
                     controls: Sequence[str] = DEFAULT_CONTROLS) -> Dict[str, Selected]:
    """Every selection's keypoints on one frame (see the module docstring).

    The candidates are over-detected once (``over``, :func:`candidate_source` when not given);
    each distinct model runs once. ``controls``: the :data:`~pixer_cv.eval.controls.SELECTORS`
    names run at the first choice's count (default :data:`DEFAULT_CONTROLS`).
    """
    first = choices[0].policy
    over = over if over is not None else candidate_source(detector, choices)
    factor = over.factor
    cands = over.candidates("detectAndCompute", image, None)
    pts, des = _points(cands.keypoints), cands.descriptors
    resp = np.asarray([kp.response for kp in cands.keypoints], np.float64)
    m, shape = len(pts), image.shape[:2]
    n_bare = cands.n_bare
    k = min(m, first.target(n_bare))
    out: Dict[str, Selected] = {}
    if factor > 1.0:
        bare = OverDetector(detector, 1.0).candidates("detectAndCompute", image, None)
        out["bare"] = (_points(bare.keypoints), bare.descriptors)
    else:
        out["bare"] = (pts, des)
    maps: Dict[int, Any] = {}
    for c in choices:
        if m == 0:
            idx = np.arange(0)
        else:
            prob = unc = util = None
            if c.policy.needs_maps() or c.policy.needs_utility():  # a no-learning choice runs no network
                if id(c.pixer) not in maps:
                    maps[id(c.pixer)] = c.pixer.featureness(image)
                feat = maps[id(c.pixer)]
                prob, unc, _ = feat.at(pts)
                util = feat.utility_at(pts) if feat.has_utility else None
            chosen = c.policy.select(pts, prob, unc, resp, shape, n_bare=n_bare, utility_at=util)
            idx = np.arange(m) if chosen is None else np.sort(np.asarray(chosen, np.int64))
        out[c.name] = _take(pts, des, idx)
    names = tuple(controls) + (("position-prior",) if prior is not None else ())
    for name in names:
        idx = select(name, pts, resp, k, rng, cell, prior=prior, shape=shape)
        out[name] = _take(pts, des, idx)
    return out


def _take(pts: np.ndarray, des: Optional[np.ndarray], idx: np.ndarray) -> Selected:
    return pts[idx], (None if des is None else np.ascontiguousarray(des[idx]))


@dataclass
class PairResult:
    """One selection on one pair, over seeds: (seeds,) float64 pose / rotation /
    translation-direction errors (degrees; :data:`NO_POSE_DEG` without a pose), (seeds,) int
    inliers and inlier coverage (cells), and the number of matches."""

    error: np.ndarray
    rot: np.ndarray
    direction: np.ndarray
    inliers: np.ndarray
    coverage: np.ndarray
    matches: int


def match_points(ref: Selected, cur: Selected, norm: int, config: PoseQualityConfig
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """(reference points, current points), each (M, 2), matched as the VO front-end does."""
    (p_ref, d_ref), (p_cur, d_cur) = ref, cur
    if d_ref is None or d_cur is None or len(d_ref) < 2 or len(d_cur) < 1:
        return np.zeros((0, 2)), np.zeros((0, 2))
    if config.matcher == "crosscheck":
        q, t = crosscheck_best_n(d_cur, d_ref, norm, int(config.best_n))
    else:
        q, t = ratio_test_match(cv2.BFMatcher(int(norm)), d_cur, d_ref, config.ratio)
    return p_ref[t], p_cur[q]


def pair_pose(p_ref: np.ndarray, p_cur: np.ndarray, K: np.ndarray, R_gt: np.ndarray, t_gt: np.ndarray,
              frame: int, config: PoseQualityConfig) -> PairResult:
    """Pose errors of matched points over the run's seeds (seed 0: OpenCV's plain run)."""
    n = int(config.seeds)
    err, rot, dirs = (np.full(n, NO_POSE_DEG) for _ in range(3))
    inl, cov = np.zeros(n, np.int64), np.zeros(n, np.int64)
    for s in range(n):
        rel = estimate_relative_pose(p_ref, p_cur, K, seed=frame_seed(s, frame) if s else None,
                                     prob=config.prob, threshold_px=config.threshold_px,
                                     estimator=config.estimator)
        if rel is None:
            continue
        inl[s] = rel.n_inliers
        cells = (p_cur[rel.inliers] // int(config.coverage_cell)).astype(np.int64)
        cov[s] = len({(int(a), int(b)) for a, b in cells})
        if rel.n_inliers < int(config.min_inliers):
            continue
        rot[s] = rotation_error_deg(rel.R, R_gt)
        dirs[s] = direction_error_deg(rel.t, t_gt)
        err[s] = max(rot[s], dirs[s])
    return PairResult(err, rot, dirs, inl, cov, len(p_ref))


_Frames = FrameCache
"""The frame cache (:class:`pixer_cv.eval.frame_cache.FrameCache`; the name this module used)."""


def evaluate_pose_quality(sequence: "ImageSequence", detector: Describer, choices: Sequence[Choice],
                          config: PoseQualityConfig = PoseQualityConfig(), *,
                          prior: Optional["PositionPrior"] = None, seed: int = 0,
                          progress: Optional[Callable[[int], Any]] = None) -> Dict[str, Any]:
    """One sequence × detector: per-pair errors of every selection, their summaries and the
    paired comparison with :data:`REFERENCE`.

    Returns:
        ``{"pairs": [[i, j], …], "selections": names, "per_pair": {name: {"error": (P, S) list,
        "rot", "direction", "inliers", "coverage", "keypoints": (P,)}}, "summary": {name: …},
        "vs_spread": {name: …}}`` (JSON-ready).
    """
    if not choices:
        raise ValueError("pose quality needs at least one PIXER choice (the policy)")
    names = [c.name for c in choices]
    if len(set(names)) != len(names) or set(names) & {"bare", "position-prior", *POINT_CONTROLS}:
        raise ValueError(f"choice names must be unique and not a control's: {names}")
    rng = np.random.default_rng(seed)
    over = candidate_source(detector, choices)
    pairs = config.pairs_of(sequence)
    if not pairs:
        raise ValueError(f"{sequence.name}: {len(sequence)} frames give no pair at step {config.step}"
                         f"{f', baseline {config.min_baseline}' if config.min_baseline else ''}")
    frames = _Frames(lambda i: frame_selections(detector, sequence.image(i), choices, rng, prior,
                                                over=over, controls=config.controls), pairs)
    norm = int(detector.defaultNorm())
    per: Dict[str, Dict[str, list]] = {}
    for i, j in pairs:
        ref, cur = frames(i), frames(j)
        R_gt, t_gt = gt_relative_pose(sequence.poses[i], sequence.poses[j])
        for name, sel in cur.items():
            p_ref, p_cur = match_points(ref[name], sel, norm, config)
            r = pair_pose(p_ref, p_cur, sequence.K, R_gt, t_gt, j, config)
            rec = per.setdefault(name, {k: [] for k in ("error", "rot", "direction", "inliers",
                                                         "coverage", "keypoints", "matches")})
            for key in ("error", "rot", "direction", "inliers", "coverage"):
                rec[key].append(getattr(r, key).tolist())
            rec["keypoints"].append(int(len(sel[0])))
            rec["matches"].append(int(r.matches))
        if progress is not None:
            progress(1)
    return {"pairs": [list(p) for p in pairs], "selections": list(per), "per_pair": per,
            "summary": {n: summary_of(rec, config.failure_deg) for n, rec in per.items()},
            "vs_spread": paired_vs([{"per_pair": per, "sequence": sequence.name,
                                     "pairs": [list(p) for p in pairs]}], config.failure_deg)}


def summary_of(rec: Dict[str, list], failure_deg: float = FAILURE_DEG) -> Dict[str, Any]:
    """:func:`~pixer_cv.eval.pose_stats.summarise` of one selection's per-pair record, with the
    median direction error, inliers, coverage and keypoints."""
    out = summarise(np.asarray(rec["error"]), np.asarray(rec["rot"]), failure_deg)
    out["median_dir_deg"] = float(np.median(rec["direction"]))
    out["median_inliers"] = float(np.median(rec["inliers"]))
    out["median_coverage"] = float(np.median(rec["coverage"]))
    out["keypoints_mean"] = float(np.mean(rec["keypoints"]))
    return out


def cluster_key(row: Dict[str, Any], pair: Sequence[int]) -> Tuple[str, int, int]:
    """A frame pair's bootstrap cluster: (sequence identity — its ``path`` where the row has
    one, else its name —, first frame, second frame). Rows of one sequence at different steps
    share a cluster only where they share the frame pair."""
    i, j = (int(f) for f in pair)
    return str(row.get("path") or row.get("sequence", "")), i, j


class _Clusters:
    """Per-cluster sums of per-case quantities over the rows (one job: the bookkeeping)."""

    def __init__(self) -> None:
        self.sums: Dict[Tuple[str, int, int], Dict[str, float]] = {}

    def add(self, key: Tuple[str, int, int], **values: float) -> None:
        acc = self.sums.setdefault(key, {})
        for k, v in values.items():
            acc[k] = acc.get(k, 0.0) + float(v)

    def column(self, name: str) -> List[float]:
        return [self.sums[k].get(name, 0.0) for k in sorted(self.sums)]


def paired_vs(rows: Sequence[Dict[str, Any]], failure_deg: float = FAILURE_DEG,
              reference: str = REFERENCE, n_boot: int = 2000) -> Dict[str, Dict[str, Any]]:
    """Every selection against ``reference`` over ``rows`` (each ``{"sequence", "pairs",
    "per_pair", "path"?}``, e.g. one sequence × detector, or all detectors of a sequence: pooled).

    A case is a (row, pair, seed); a cluster is a frame pair (:func:`cluster_key`): a pair's
    detectors and seeds are resampled together. Returns per selection:

    * ``log_error_diff`` — the primary statistic: mean per-case log_error(A) − log_error(B)
      (:func:`~pixer_cv.eval.pose_stats.log_error`) and its bootstrap ``interval``;
    * ``failure_diff`` (failure rate of A minus B's at ``failure_deg``), its ``interval``, the
      rates; ``failure_diffs`` at 5/10/20° (``{"5": {"diff", "interval", "rate",
      "reference_rate"}, …}``);
    * ``power`` — the power line at ``failure_deg``
      (:func:`~pixer_cv.eval.pose_stats.resolvable_reduction`: ``mde``, ``relative``);
    * ``cases``, ``clusters`` and ``sign_test`` — one value per cluster: the mean over its rows
      of (median error of A − median of B over seeds); wins where it is < 0.
    """
    if not rows:
        raise ValueError("paired_vs needs at least one row")
    levels = sorted({float(failure_deg), *AUC_DEG})
    out: Dict[str, Dict[str, Any]] = {}
    names = [n for n in rows[0]["per_pair"] if n != reference]
    for name in names:
        cl = _Clusters()
        for row in rows:
            if "pairs" not in row or len(row["pairs"]) != len(row["per_pair"][name]["error"]):
                raise ValueError(f"row {row.get('sequence')!r}: needs its frame pairs, one per error row")
            ea = np.asarray(row["per_pair"][name]["error"], np.float64)
            eb = np.asarray(row["per_pair"][reference]["error"], np.float64)
            la, lb = log_error(ea), log_error(eb)
            med = np.median(ea, axis=1) - np.median(eb, axis=1)
            for p, pair in enumerate(row["pairs"]):
                fails = {}
                for t in levels:
                    fa, fb = float((ea[p] > t).sum()), float((eb[p] > t).sum())
                    fails.update({f"a{t:g}": fa, f"b{t:g}": fb, f"d{t:g}": fa - fb})
                cl.add(cluster_key(row, pair), cases=ea.shape[1], rows=1.0, median_diff=med[p],
                       log_diff=float((la[p] - lb[p]).sum()), **fails)
        counts = cl.column("cases")
        total = float(sum(counts))

        def diff(t: float) -> Dict[str, Any]:
            mean, lo, hi = cluster_bootstrap(cl.column(f"d{t:g}"), counts, n_boot=n_boot)
            return {"diff": mean, "interval": [lo, hi], "rate": sum(cl.column(f"a{t:g}")) / total,
                    "reference_rate": sum(cl.column(f"b{t:g}")) / total}

        at = {f"{t:g}": diff(t) for t in levels}
        main = at[f"{float(failure_deg):g}"]
        log_mean, log_lo, log_hi = cluster_bootstrap(cl.column("log_diff"), counts, n_boot=n_boot)
        per_cluster = np.asarray(cl.column("median_diff")) / np.asarray(cl.column("rows"))
        out[name] = {"log_error_diff": {"mean": log_mean, "interval": [log_lo, log_hi]},
                     "failure_diff": main["diff"], "interval": main["interval"],
                     "failure_rate": main["rate"], "reference_failure_rate": main["reference_rate"],
                     "failure_diffs": {k: at[k] for k in (f"{t:g}" for t in AUC_DEG)},
                     "power": resolvable_reduction(cl.column(f"d{float(failure_deg):g}"), counts,
                                                   main["reference_rate"]),
                     "cases": int(total), "clusters": len(counts),
                     "sign_test": sign_test(per_cluster, np.zeros_like(per_cluster))}
    return out
