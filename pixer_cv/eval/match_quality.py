"""Ground-truth correctness of matches under keypoint selections (no RANSAC, no trajectory).

The VO table measures a selection through a chaotic chain (RANSAC samples, drift). This
module measures what a selection is supposed to improve directly: of the correspondences
that survive the ratio test between two frames, how many agree with the *ground-truth*
epipolar geometry? For a frame pair with known poses, the true essential matrix is
``E = [t]ₓ R`` with ``X_ref = R · X_cur + t`` (the current camera in the reference one),
``F = K⁻ᵀ E K⁻¹``, and a match is *correct* when its Sampson distance to ``F`` is below a
pixel threshold (a mismatch lying on its epipolar line also passes: the test is necessary,
not sufficient, the usual "epipolar precision").

Every selection keeps the same number of keypoints per frame (equal-count comparison) and is
applied to both frames of a pair before matching, as in the VO:

* ``all`` — every detected keypoint (the baseline);
* ``pixer`` — a :mod:`pixer_cv.policies` policy's keypoint-level selection (e.g. ``auto``);
* ``score-top`` — the top-k by S = P·(1 − U), no spreading;
* ``spread`` — the top-k by detector response, spread over the policy's grid;
* ``response`` — the top-k by detector response;
* ``random`` — a uniform random subset (median over draws is not needed: many pairs);
* ``ssc``, ``quadtree`` — the top-k by response spread by square covering / ORB-SLAM's quadtree
  (:mod:`pixer_cv.eval.controls`).

When the policy over-detects (``pool`` > 1, the count-preserving default), ``all`` is the bare
detector's own output and every other selection chooses the policy's target count (the bare
count) from the same over-detected candidates. Without over-detection, when the policy keeps
everything on a frame (fewer keypoints than its budget), ``keep`` (a fraction) sets the count
instead, so sparse frames are measured too.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..overdetect import OverDetector
from ..policies import Policy, featureness_score, keep_count, spread_select
from ..protocols import Describer
from .frame_cache import FrameCache
from .matching import ratio_test_match
from .position_prior import PositionPrior
from .controls import select

if TYPE_CHECKING:  # annotations only
    from ..data.sequences import Sequence as ImageSequence
    from ..runtime.pixer import Featureness, Pixer

SELECTIONS = ("all", "pixer", "score-top", "spread", "response", "random", "ssc", "quadtree")

RANKED_QUANTITIES = ("S", "P", "U", "response")
"""Per-keypoint quantities whose within-frame rank is related to match correctness by
:func:`evaluate_selections` (``by_rank``): S = P·(1 − U), P, U, detector response."""


def within_frame_quantile(values: np.ndarray) -> np.ndarray:
    """(N,) float64 rank quantile in [0, 1] of each value within its frame (ties by order)."""
    v = np.asarray(values, np.float64).reshape(-1)
    if len(v) < 2:
        return np.zeros(len(v))
    return np.argsort(np.argsort(v, kind="stable"), kind="stable") / (len(v) - 1.0)


def gt_fundamental(T_wc_ref: np.ndarray, T_wc_cur: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(3, 3) float64 F with ``x_refᵀ F x_cur = 0`` for pixel points of a true correspondence.

    Args:
        T_wc_ref, T_wc_cur: (4, 4) or (3, 4) camera-to-world poses.
        K: (3, 3) intrinsics.
    """
    from .pose_stats import as_4x4

    T_ref_cur = np.linalg.inv(as_4x4(T_wc_ref)) @ as_4x4(T_wc_cur)
    R, t = T_ref_cur[:3, :3], T_ref_cur[:3, 3]
    if np.linalg.norm(t) < 1e-12:
        raise ValueError("the two poses have the same camera centre: epipolar geometry is undefined")
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    Kinv = np.linalg.inv(np.asarray(K, np.float64))
    return Kinv.T @ (tx @ R) @ Kinv


def sampson_px(F: np.ndarray, pts_ref: np.ndarray, pts_cur: np.ndarray) -> np.ndarray:
    """(M,) float64 Sampson distance in pixels of matches ``pts_ref[i] ↔ pts_cur[i]`` ((M, 2))."""
    pr = np.c_[np.asarray(pts_ref, np.float64).reshape(-1, 2), np.ones(len(pts_ref))]
    pc = np.c_[np.asarray(pts_cur, np.float64).reshape(-1, 2), np.ones(len(pts_cur))]
    Fx = pc @ F.T          # F · x_cur
    Ftx = pr @ F           # Fᵀ · x_ref
    num = np.einsum("ij,ij->i", pr, Fx)
    den = Fx[:, 0] ** 2 + Fx[:, 1] ** 2 + Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2
    return np.abs(num) / np.sqrt(np.maximum(den, 1e-300))


def pairs_by_baseline(centres: np.ndarray, min_baseline: float, stride: int = 1,
                      max_gap: int = 30) -> List[Tuple[int, int]]:
    """ScoredFrame pairs (i, j): for every ``stride``-th i, the first j > i whose camera centre is at
    least ``min_baseline`` (GT units) away, within ``max_gap`` frames (else no pair for i)."""
    c = np.asarray(centres, np.float64)
    if min_baseline <= 0 or stride < 1 or max_gap < 1:
        raise ValueError("min_baseline must be > 0 and stride, max_gap ≥ 1")
    out = []
    for i in range(0, len(c) - 1, stride):
        for j in range(i + 1, min(len(c), i + max_gap + 1)):
            if np.linalg.norm(c[j] - c[i]) >= min_baseline:
                out.append((i, j))
                break
    return out


@dataclass
class ScoredFrame:
    """One frame's detections: (N, 2) points, (N,) responses, (N, D) descriptors, (N,) S."""

    points: np.ndarray
    responses: np.ndarray
    descriptors: Optional[np.ndarray]
    prob: np.ndarray
    unc: np.ndarray
    selections: Dict[str, np.ndarray] = field(default_factory=dict)
    ranks: Dict[str, np.ndarray] = field(default_factory=dict)
    n_bare: Optional[int] = None  # the bare detector's count when these are candidates
    bare: Optional["ScoredFrame"] = None  # the bare detector's own frame (baseline ``all``)
    utility: Optional[np.ndarray] = None  # (N,) utility-head map at the keypoints, if any


def detect_scored(detector: Describer, pixer: "Pixer", image: np.ndarray, factor: float = 1.0,
                  maps: Optional["Featureness"] = None, widen: bool = False,
                  over: Optional[OverDetector] = None) -> ScoredFrame:
    """Detect + describe ``image`` (over-detecting by ``factor``, :mod:`pixer_cv.overdetect`)
    and sample PIXER's P and U at the keypoints (from ``maps``, ``pixer.featureness(image)``'s
    result, when given: one network pass serves several detections of the frame)."""
    over = over if over is not None else OverDetector(detector, factor, widen)
    cands = over.candidates("detectAndCompute", image, None)
    kps, des = list(cands.keypoints), cands.descriptors
    pts = cv2.KeyPoint_convert(list(kps)).reshape(-1, 2).astype(np.float64) if len(kps) else np.zeros((0, 2))
    resp = np.asarray([kp.response for kp in kps], np.float32)
    prob, unc = np.zeros(0, np.float32), np.zeros(0, np.float32)
    feat = maps if maps is not None else pixer.featureness(image)
    utility = np.zeros(0, np.float32) if feat.has_utility else None
    if len(pts):
        prob, unc, _ = feat.at(pts)
        if feat.has_utility:
            utility = feat.utility_at(pts)
    return ScoredFrame(pts, resp, des, np.asarray(prob, np.float32), np.asarray(unc, np.float32),
                 n_bare=cands.n_bare if factor > 1.0 else None, utility=utility)


def select_all(frame: ScoredFrame, policy: Policy, keep: float, rng: np.random.Generator,
               shape: Tuple[int, int], cell: int = 32, prior: Optional[PositionPrior] = None
               ) -> Dict[str, np.ndarray]:
    """Indices kept by every selection of :data:`SELECTIONS` (equal counts, see module doc)."""
    n = len(frame.points)
    idx_all = np.arange(n)
    s = featureness_score(frame.prob, frame.unc)
    n_bare = n if frame.n_bare is None else frame.n_bare
    chosen = (policy.select(frame.points, frame.prob, frame.unc, frame.responses, shape, n_bare=n_bare,
                            utility_at=frame.utility) if n else None)
    if chosen is not None:
        k = len(chosen)
    elif frame.n_bare is not None:  # over-detected candidates: the policy's target count
        k = min(n, policy.target(n_bare))
    else:
        k = keep_count(keep, n)
    pixer = np.sort(np.asarray(chosen)) if chosen is not None else spread_select(
        frame.points, s, k, cell, frame.responses)
    out = {"all": idx_all, "pixer": pixer}
    names = SELECTIONS[2:] + (("position-prior",) if prior is not None else ())
    for name in names:  # the controls, each defined once (pixer_cv.eval.controls)
        out[name] = select(name, frame.points, frame.responses, k, rng, cell, score=s, prior=prior, shape=shape)
    return out


def _rank_keys(frame: "ScoredFrame") -> Dict[str, np.ndarray]:
    return {"S": within_frame_quantile(featureness_score(frame.prob, frame.unc)),
            "P": within_frame_quantile(frame.prob), "U": within_frame_quantile(frame.unc),
            "response": within_frame_quantile(frame.responses)}


@dataclass
class SelectionStats:
    """Sums over pairs for one selection."""

    pairs: int = 0
    keypoints: int = 0
    matches: int = 0
    correct: int = 0
    cells: int = 0  # grid cells (``coverage_cell`` px) holding ≥ 1 correct match, summed

    def as_dict(self) -> Dict[str, float]:
        p = max(self.pairs, 1)
        return {"pairs": self.pairs, "kp_per_frame": self.keypoints / p,
                "matches_per_pair": self.matches / p, "correct_per_pair": self.correct / p,
                "precision": self.correct / max(self.matches, 1), "cells_per_pair": self.cells / p}


def evaluate_selections(
    sequence: "ImageSequence", detector: Describer, pixer: "Pixer", policy: Policy,
    pairs: Sequence[Tuple[int, int]], *, keep: float = 0.7, threshold_px: float = 1.0,
    ratio: float = 0.8, seed: int = 0, coverage_cell: int = 64, bins: int = 5,
    progress: Optional[Callable[[int], Any]] = None, prior: Optional[PositionPrior] = None,
) -> Dict[str, Dict[str, float]]:
    """Per-selection match statistics over ``pairs`` of ``sequence``.

    Args:
        sequence: with ``image(i)``, ``poses``, ``K``; detector: the bare detector; pixer: P, U
            (and utility) at the keypoints; policy: measured as ``pixer`` (must ``select``).
        pairs: (reference, current) frame indices, e.g. from :func:`pairs_by_baseline`.
        keep: fraction kept on frames the policy leaves untouched (see module doc).
        threshold_px: Sampson distance below which a match is correct.
        prior: adds the ``position-prior`` selection (same count and grid, by where a keypoint is).

    Returns:
        ``{selection: SelectionStats.as_dict()}`` for every name in :data:`SELECTIONS`, and
        ``"by_rank"``: ``{key: [precision per bin]}`` for :data:`RANKED_QUANTITIES` — the matches of
        ``all`` split into ``bins`` equal bins of the current keypoint's within-frame rank
        quantile (bin 0 = lowest S / P / U / response).
    """
    if not policy.selects():
        raise ValueError(f"policy {policy!r} has no keypoint-level selection to measure")
    if not 0.0 < keep <= 1.0:
        raise ValueError(f"keep must be in (0, 1], got {keep}")
    if int(bins) < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    matcher = cv2.BFMatcher(int(detector.defaultNorm()), crossCheck=False)
    # each frame computed once, at its first read, and kept until its last pair (any order)
    frames = FrameCache(_ScoredFrames(sequence, detector, pixer, policy, keep, np.random.default_rng(seed),
                                      prior), pairs)
    names = SELECTIONS + (("position-prior",) if prior is not None else ())
    stats = {name: SelectionStats() for name in names}
    rank_hits = {key: np.zeros((2, bins)) for key in RANKED_QUANTITIES}  # rows: matches, correct
    for i, j in pairs:
        ref0, cur0 = frames(i), frames(j)
        F = gt_fundamental(sequence.poses[i], sequence.poses[j], sequence.K)
        for name in names:
            ref, cur = (ref0.bare, cur0.bare) if name == "all" and cur0.bare is not None else (ref0, cur0)
            hits = _score_pair(stats[name], ref, cur, name, F, matcher, ratio, threshold_px, coverage_cell)
            if hits is not None and name == "all":
                q, ok = hits
                for key, quant in cur0.ranks.items():
                    b = np.minimum((quant[q] * bins).astype(np.int64), bins - 1)
                    rank_hits[key][0] += np.bincount(b, minlength=bins)
                    rank_hits[key][1] += np.bincount(b, weights=ok.astype(np.float64), minlength=bins)
        if progress is not None:
            progress(1)
    out: Dict[str, Any] = {name: s.as_dict() for name, s in stats.items()}
    out["by_rank"] = {key: (h[1] / np.maximum(h[0], 1)).tolist() for key, h in rank_hits.items()}
    return out


class _ScoredFrames:
    """``compute(i)``: frame ``i`` detected, scored and selected (the computation
    :class:`~pixer_cv.eval.frame_cache.FrameCache` runs once per frame)."""

    def __init__(self, sequence: "ImageSequence", detector: Describer, pixer: "Pixer", policy: Policy,
                 keep: float, rng: np.random.Generator, prior: Optional[PositionPrior]) -> None:
        self.sequence, self.detector, self.pixer, self.policy = sequence, detector, pixer, policy
        self.keep, self.rng, self.prior = keep, rng, prior
        self.factor = policy.over_detection()
        self.over = OverDetector(detector, self.factor, policy.widens())  # one twin for the sequence

    def __call__(self, i: int) -> ScoredFrame:
        image = self.sequence.image(i)
        maps = self.pixer.featureness(image)
        f = detect_scored(self.detector, self.pixer, image, self.factor, maps, over=self.over)
        f.selections = select_all(f, self.policy, self.keep, self.rng, image.shape[:2], prior=self.prior)
        if self.factor > 1.0:  # the baseline is the bare detector's own output
            f.bare = detect_scored(self.detector, self.pixer, image, maps=maps)
            f.bare.selections = {"all": np.arange(len(f.bare.points))}
        f.ranks = _rank_keys(f.bare if f.bare is not None else f)
        return f


def _score_pair(st: "SelectionStats", ref: ScoredFrame, cur: ScoredFrame, name: str, F: np.ndarray,
                matcher: cv2.DescriptorMatcher, ratio: float, threshold_px: float,
                coverage_cell: int) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Match selection ``name`` of ``cur`` to ``ref``, add to ``st``; (query indices, correct)
    of the matches, or None when nothing matched."""
    si, sj = ref.selections[name], cur.selections[name]
    st.pairs += 1
    st.keypoints += len(sj)
    if ref.descriptors is None or cur.descriptors is None or len(si) < 2 or len(sj) < 1:
        return None
    q, t = ratio_test_match(matcher, cur.descriptors[sj], ref.descriptors[si], ratio)
    if not len(q):
        return None
    p_cur, p_ref = cur.points[sj][q], ref.points[si][t]
    ok = sampson_px(F, p_ref, p_cur) < threshold_px
    st.matches += len(q)
    st.correct += int(ok.sum())
    cells = (p_cur[ok] // coverage_cell).astype(np.int64)
    st.cells += len({(int(a), int(b)) for a, b in cells})
    return q, ok
