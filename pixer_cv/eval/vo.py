"""Frame-to-frame monocular visual odometry for evaluating feature detectors.

The pipeline follows the classic "pySLAM-style" essential-matrix VO (re-implemented here
from its description): per frame, detect and describe with any object exposing
``detectAndCompute(image, mask)`` and ``defaultNorm()`` (an OpenCV ``Feature2D``, a
``pixer_cv.features`` entry, or a ``pixer_cv.wrap(...)`` detector); brute-force kNN
matching (k=2) against the reference frame with Lowe's ratio test (0.8);
``cv2.findEssentialMat(cur, ref, K, RANSAC, 0.999, 1.0)``; ``cv2.recoverPose`` (with a
large cheirality depth limit, see :func:`estimate_relative_pose`); the
translation is scaled by the ground-truth distance between the two camera centres.
When the median pixel shift of the matches is below 1.5 px, or RANSAC keeps fewer than
5 inliers, the frame's update is skipped: its pose is that of the reference frame and
the next frame is matched against the same reference.

The pose core (relative pose, the tracker, the per-frame log and the result) is in
:mod:`pixer_cv.eval.core`, shared with the KLT front-end (:mod:`pixer_cv.eval.klt`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple

import cv2
import numpy as np

from ..features import detector_name
from ..protocols import Describer, Feature2DLike, bare_count, reported_cost
from ..runtime.preprocess import pixel_index
from .core import (FrameLog, SequenceLike, Tracker, VOConfig, VOResult, control_rng,
                   open_sequence)
from .matching import crosscheck_best_n, ratio_test_match
from .controls import Control, apply_control, check_control

KeepMaskFn = Callable[[int, np.ndarray], Optional[np.ndarray]]
"""``fn(frame_index, image) -> (H, W) mask`` (non-zero = keep) or None for "keep all"."""


# --------------------------------------------------------------------------- image level
def _in_mask(mask: Optional[np.ndarray], pts: np.ndarray) -> np.ndarray:
    if mask is None:
        return np.ones(len(pts), dtype=bool)
    rows, cols = pixel_index(pts, mask.shape[:2])  # the package's pixel-centre rule
    return mask[rows, cols] > 0


MatchCache = Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray, float]]
"""(reference frame, current frame) → (query indices, train indices, matching ms)."""


@dataclass
class FrameFeatures:
    """One frame's detections as the matching front-end uses them.

    Attributes:
        index: frame index.
        points: (N, 2) float64 keypoint positions.
        descriptors: (N, D) descriptors, or None when the frame has no keypoint.
        keep_mask: the ``keep_mask_fn`` mask of the frame (or None).
        score: (N,) float64 S = P·(1 − U) for ``order="featureness"`` (else empty).
    """

    index: int
    points: np.ndarray
    descriptors: Optional[np.ndarray]
    keep_mask: Optional[np.ndarray] = None
    score: np.ndarray = field(default_factory=lambda: np.zeros(0))


def detect_frame(detector: Describer, image: np.ndarray) -> Tuple[List[cv2.KeyPoint], Optional[np.ndarray], float]:
    """``detector.detectAndCompute(image, None)`` → (keypoints, descriptors, cost in ms).

    The cost is the measured time, or — for a detector that reports its own (a replay of a
    recording, :class:`pixer_cv.eval.replay.ReplayDetector`) — the recorded one.
    """
    t0 = time.perf_counter()
    kps, des = detector.detectAndCompute(image, None)
    return (list(kps) if kps is not None else []), des, charged_ms(detector, t0)


def charged_ms(detector: Feature2DLike, t0: float) -> float:
    """The cost of the detector call that started at ``t0`` (``time.perf_counter``): measured,
    or the recorded time for a detector that reports its own (``reported_cost_ms()``: replays
    and memos of recorded detections)."""
    reported = reported_cost(detector)
    return reported if reported is not None else (time.perf_counter() - t0) * 1e3


def correspondences(cur: FrameFeatures, ref: FrameFeatures, matcher: cv2.DescriptorMatcher, config: VOConfig,
                    match_cache: Optional["MatchCache"]) -> Tuple[np.ndarray, np.ndarray, float]:
    """Matched (reference points, current points), each (M, 2) float64, and the matching cost
    in ms charged for a cached pair (0 when matched now: the caller's clock measures it)."""
    empty = np.zeros((0, 2))
    if cur.descriptors is None or ref.descriptors is None or len(ref.descriptors) < 2:
        return empty, empty, 0.0
    key = (ref.index, cur.index)
    cached_ms = 0.0
    if match_cache is not None and key in match_cache:
        qi, ti, cached_ms = match_cache[key]
    else:
        t_m = time.perf_counter()
        if config.matcher == "crosscheck":
            qi, ti = crosscheck_best_n(cur.descriptors, ref.descriptors, config.norm, config.best_n)
        else:
            qi, ti = ratio_test_match(matcher, cur.descriptors, ref.descriptors, config.ratio,
                                      config.order, cur.score, ref.score)
        if match_cache is not None:
            match_cache[key] = (qi, ti, (time.perf_counter() - t_m) * 1e3)
    if not len(qi):
        return empty, empty, cached_ms
    p_cur, p_ref = cur.points[qi], ref.points[ti]
    if cur.keep_mask is not None or ref.keep_mask is not None:
        sel = _in_mask(cur.keep_mask, p_cur) & _in_mask(ref.keep_mask, p_ref)
        p_cur, p_ref = p_cur[sel], p_ref[sel]
    return p_ref, p_cur, cached_ms


@dataclass
class _MatchingRun:
    """One matching-front-end run's state: the per-frame step of :func:`run_vo`."""

    detector: Describer
    config: VOConfig
    tracker: Tracker
    control: Optional[Control]
    rng: np.random.Generator
    keep_mask_fn: Optional[KeepMaskFn]
    match_cache: Optional[MatchCache]
    log: FrameLog = field(default_factory=FrameLog)

    def __post_init__(self) -> None:
        self.matcher = cv2.BFMatcher(int(self.detector.defaultNorm()), crossCheck=False)

    def features(self, k: int, image: np.ndarray) -> Tuple[FrameFeatures, int, float, float]:
        """Frame ``k``'s features, keypoint count, detection cost (ms) and its measured time."""
        t0 = time.perf_counter()
        kps, des, det_ms = detect_frame(self.detector, image)
        measured = (time.perf_counter() - t0) * 1e3
        if self.control is not None:
            kps, des = apply_control(kps, des, self.control, self.rng,
                                     bare_count(self.detector))
        self.log.note_mask(self.detector)
        frame = FrameFeatures(k, np.zeros((0, 2)), None,
                              self.keep_mask_fn(k, image) if self.keep_mask_fn is not None else None)
        if des is not None and kps:
            frame.points = cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float64)
            frame.descriptors = des
        if self.config.order == "featureness" and len(frame.points):
            p_at, u_at = self.detector.keypoint_featureness(kps)
            frame.score = (p_at * (1.0 - u_at)).astype(np.float64)
        return frame, len(kps), det_ms, measured

    def step(self, k: int, image: np.ndarray) -> None:
        """Detect, match against the reference, estimate the pose, log the frame."""
        t0 = time.perf_counter()
        frame, n_kp, det_ms, det_measured = self.features(k, image)
        tr, m_count, inl, ok, cached_ms = self.tracker, 0, 0, k == 0, 0.0
        if k > 0:
            p_ref, p_cur, cached_ms = correspondences(frame, tr.ref_frame, self.matcher, self.config,
                                                      self.match_cache)
            m_count = len(p_cur)
            self.log.short_frames += int(self.config.best_n > 0 and m_count < self.config.best_n)
            inl, ok = tr.step(k, p_ref, p_cur)
        # a frame becomes the reference when its pose was estimated, or when the reference
        # has nothing to match against
        if k == 0 or ok or tr.ref_frame.descriptors is None:
            tr.set_reference(k, frame)
        elapsed = (time.perf_counter() - t0) * 1e3 - det_measured + det_ms + cached_ms
        self.log.add(n_kp, m_count, inl, elapsed, ok)


def run_vo(
    sequence: SequenceLike,
    detector: Describer,
    config: Optional[VOConfig] = None,
    *,
    seed: int = 0,
    control: Optional[Control] = None,
    keep_mask_fn: Optional[KeepMaskFn] = None,
    max_frames: Optional[int] = None,
    progress: Optional[Callable[[int], Any]] = None,
    match_cache: Optional[MatchCache] = None,
    **options: Any,
) -> VOResult:
    """Frame-to-frame monocular VO of ``sequence`` (a Sequence or a path) with ``detector``
    (``detectAndCompute(image, mask)`` and ``defaultNorm()``).

    Args:
        config: :class:`VOConfig`; ``**options`` replace single fields (``estimator="usac"``).
        seed: seeds RANSAC (see :mod:`pixer_cv.eval.core`) and the random control.
        control: an equal-count control (``("random"|"response"|"spread", fraction)``)
            applied after ``detectAndCompute``.
        keep_mask_fn: ``fn(frame_index, image) -> (H, W) mask`` (non-zero keeps): matches are
            kept only where both points lie in their frame's mask (the paper's variant:
            correspondences, not keypoints, filtered before RANSAC). Its time is counted.
        max_frames: use only the first frames; progress: called with 1 after every frame.
        match_cache: a dict shared by runs that see the same keypoints per frame (the seeds
            of one replayed detector, not the random control): each (reference, current)
            pair is matched once and replayed, charged the recorded matching time (exact:
            matching is deterministic).
    """
    config = (config or VOConfig()).with_options(**options)
    config = config.with_options(norm=int(detector.defaultNorm()))
    if config.order == "featureness" and not callable(getattr(detector, "keypoint_featureness", None)):
        raise ValueError("order='featureness' needs a pixer_cv.wrap(...) detector "
                         "(it reads per-keypoint P and U from it)")
    sequence = open_sequence(sequence, max_frames)
    control = check_control(control) if control is not None else None
    if len(sequence) < 1:
        raise ValueError("empty sequence")
    run = _MatchingRun(detector, config, Tracker(sequence.K, sequence.poses, seed, config), control,
                       control_rng(seed), keep_mask_fn, match_cache)
    for k in range(len(sequence)):
        run.step(k, sequence.image(k))
        if progress is not None:
            progress(1)
    res = run.log.result(run.tracker, sequence.name, detector_name(detector), seed, control)
    if config.best_n > 0:
        res.extra["short_frames"] = run.log.short_frames
    return res
