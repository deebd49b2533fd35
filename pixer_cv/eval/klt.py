"""KLT-tracking monocular VO front-end (the other common way VO code uses a detector).

Re-implemented from its description: detect keypoints (only their positions are used), track
them frame to frame with pyramidal Lucas–Kanade (``cv2.calcOpticalFlowPyrLK``, window 21×21,
3 pyramid levels), estimate the essential matrix between the reference frame's tracked points
and their new positions, ``recoverPose``, scale from the ground truth — the same pose core,
skip rule and metrics as the descriptor-matching front-end (:mod:`pixer_cv.eval.vo`).
When fewer than ``min_tracks`` tracks survive (default 1500), the current frame is re-detected
and its detections replace the tracks. This is how tracking VO code treats its detector: a
detector that returns fewer keypoints makes it re-detect more often.

Forward–backward check (off by default, ``fb_check=True``): every point tracked ref → cur is
tracked back cur → ref, and kept only if it lands within ``fb_max_px`` of where it started —
a standard filter for drifting tracks at occlusions and on repetitive texture.

Seeds. Tracking VO is most fragile at initialisation, so seed ``s`` also starts the run at
frame ``s · start_step`` (and, like the matching front-end, seeds ≥ 1 shuffle the
correspondences before RANSAC). Compare a detector's variants seed by seed: they share the
start frame.

Keypoint counts. ``VOResult.kp_mean`` is the mean number of keypoints per *detection* (after
any control), so the equal-count controls of the table keep the same fraction at every
re-detection; the per-frame track counts are ``n_keypoints``; ``extra`` holds the number of
detections.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional, Tuple

import cv2
import numpy as np

from ..protocols import Feature2DLike, bare_count
from .controls import Control, apply_control, check_control
from .core import FrameLog, SequenceLike, Tracker, VOConfig, VOResult, control_rng, open_sequence
from .vo import charged_ms, detector_name


@dataclass(frozen=True)
class KLTOptions:
    """Settings of the KLT front-end.

    Attributes:
        win: Lucas–Kanade window size in pixels (square).
        levels: pyramid levels above the base image (``maxLevel``).
        min_tracks: re-detect when fewer tracks than this survive.
        fb_check: forward–backward consistency check of every track.
        fb_max_px: largest forward–backward error kept, in pixels.
        start_step: seed ``s`` starts at frame ``s · start_step``.
    """

    win: int = 21
    levels: int = 3
    min_tracks: int = 1500
    fb_check: bool = False
    fb_max_px: float = 1.0
    start_step: int = 3

    def __post_init__(self) -> None:
        if int(self.win) < 3 or int(self.levels) < 0 or int(self.min_tracks) < 1:
            raise ValueError(f"bad KLT options: win={self.win} (≥ 3), levels={self.levels} (≥ 0), "
                             f"min_tracks={self.min_tracks} (≥ 1)")
        if not float(self.fb_max_px) > 0 or int(self.start_step) < 0:
            raise ValueError(f"fb_max_px must be > 0 and start_step ≥ 0, got {self.fb_max_px}, "
                             f"{self.start_step}")


_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)


def track(ref_img: np.ndarray, cur_img: np.ndarray, pts: np.ndarray,
          options: KLTOptions = KLTOptions()) -> Tuple[np.ndarray, np.ndarray]:
    """Track ``pts`` from ``ref_img`` to ``cur_img`` with pyramidal Lucas–Kanade.

    Args:
        ref_img, cur_img: (H, W) uint8 greyscale frames.
        pts: (M, 2) float32 pixel positions in ``ref_img``.
        options: window, levels and the optional forward–backward check.

    Returns:
        (reference points, current points), each (K, 2) float32: the tracks that were found,
        lie inside the current image and (with ``fb_check``) pass the check.
    """
    pts = np.ascontiguousarray(pts, np.float32).reshape(-1, 2)
    if len(pts) == 0:
        return pts, pts.copy()
    win = (int(options.win), int(options.win))
    lk = dict(winSize=win, maxLevel=int(options.levels), criteria=_CRITERIA)
    cur, status, _ = cv2.calcOpticalFlowPyrLK(ref_img, cur_img, pts.reshape(-1, 1, 2), None, **lk)
    cur = cur.reshape(-1, 2)
    h, w = cur_img.shape[:2]
    good = (status.ravel() == 1) & np.isfinite(cur).all(axis=1)
    good &= (cur[:, 0] >= 0) & (cur[:, 0] <= w - 1) & (cur[:, 1] >= 0) & (cur[:, 1] <= h - 1)
    if options.fb_check and good.any():
        back, st2, _ = cv2.calcOpticalFlowPyrLK(cur_img, ref_img, cur.reshape(-1, 1, 2), None, **lk)
        err = np.linalg.norm(back.reshape(-1, 2) - pts, axis=1)
        good &= (st2.ravel() == 1) & (err <= float(options.fb_max_px))
    return pts[good], cur[good]


@dataclass
class _KLTRun:
    """One KLT-front-end run's state: the per-frame step of :func:`run_klt_vo`."""

    detector: Feature2DLike
    options: KLTOptions
    tracker: Tracker
    control: Optional[Control]
    rng: np.random.Generator
    log: FrameLog = field(default_factory=FrameLog)
    detections: List[int] = field(default_factory=list)
    ref_img: Optional[np.ndarray] = None
    ref_pts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))

    def detect(self, image: np.ndarray) -> float:
        """Detect on ``image`` (the new reference points); returns the charged cost in ms."""
        t0 = time.perf_counter()
        kps = list(self.detector.detect(image, None) or ())
        ms = charged_ms(self.detector, t0)
        if self.control is not None:
            kps, _ = apply_control(kps, None, self.control, self.rng, bare_count(self.detector))
        self.ref_pts = (cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float32) if kps
                        else np.zeros((0, 2), np.float32))
        self.detections.append(len(self.ref_pts))
        return ms

    def start(self, image: np.ndarray) -> None:
        """Frame 0: the first detection (its cost is the frame's)."""
        self.ref_img = image
        ms = self.detect(image)
        self.log.add(len(self.ref_pts), 0, 0, ms, True)
        self.log.note_mask(self.detector)

    def step(self, k: int, image: np.ndarray) -> None:
        """Track the reference points into frame ``k``, estimate its pose, re-detect when the
        tracks run low (and after losing them), log the frame."""
        t0 = time.perf_counter()
        p_ref, p_cur = track(self.ref_img, image, self.ref_pts, self.options)
        inl, ok = self.tracker.step(k, p_ref.astype(np.float64), p_cur.astype(np.float64))
        charged = 0.0
        lost = not ok and len(p_cur) < 5
        if ok or lost:  # lost: nothing left to track from the reference: restart from this frame
            self.tracker.set_reference(k)
            self.ref_img, self.ref_pts = image, (p_cur if ok else np.zeros((0, 2), np.float32))
        if (ok or lost) and len(self.ref_pts) < self.options.min_tracks:
            t_d = time.perf_counter()
            det_ms = self.detect(image)
            charged = det_ms - (time.perf_counter() - t_d) * 1e3  # recorded minus measured
            self.log.note_mask(self.detector)
        self.log.add(len(p_cur), len(p_cur), inl, (time.perf_counter() - t0) * 1e3 + charged, ok)


def run_klt_vo(
    sequence: SequenceLike,
    detector: Feature2DLike,
    config: Optional[VOConfig] = None,
    *,
    seed: int = 0,
    control: Optional[Control] = None,
    options: KLTOptions = KLTOptions(),
    max_frames: Optional[int] = None,
    progress: Optional[Callable[[int], Any]] = None,
    **config_options: Any,
) -> VOResult:
    """Monocular VO of ``sequence`` (a Sequence or a path) tracking ``detector``'s keypoints
    (``detect(image, mask)``; a :class:`~pixer_cv.eval.replay.DetectionMemo` is charged its
    recorded time) with KLT.

    Args:
        seed: RANSAC shuffle (seed ≥ 1), random control, and the start frame
            ``seed · options.start_step``.
        control: an equal-count control, applied to every detection.
        options: :class:`KLTOptions`.
        config: the pose core's :class:`~pixer_cv.eval.core.VOConfig` (its matcher fields
            are unused); ``**config_options`` replace single fields, as in ``run_vo``.
        max_frames: use only the first frames (before the start offset); progress: called
            with 1 after every frame.

    Returns:
        :class:`~pixer_cv.eval.core.VOResult` over frames ``start … N−1`` (``kp_mean`` = mean
        keypoints per detection; ``extra["detections"]`` = how many detections ran).
    """
    config = (config or VOConfig()).with_options(**config_options)
    if config.order != "none":
        raise ValueError("the KLT front-end has no correspondence order: use order='none'")
    if not isinstance(options, KLTOptions):
        raise TypeError(f"options must be KLTOptions, got {type(options).__name__}")
    if not callable(getattr(detector, "detect", None)):
        raise TypeError(f"the KLT front-end needs a detector with detect(), got {type(detector).__name__}")
    sequence = open_sequence(sequence, max_frames)
    start = int(seed) * int(options.start_step)
    if start > len(sequence) - 2:
        raise ValueError(f"seed {seed} starts at frame {start}, but the sequence has only "
                         f"{len(sequence)} frames (lower the seeds or start_step)")
    sequence = sequence.skip(start)
    control = check_control(control) if control is not None else None
    run = _KLTRun(detector, options, Tracker(sequence.K, sequence.poses, seed, config), control,
                  control_rng(seed))
    run.start(sequence.image(0))
    for k in range(1, len(sequence)):
        run.step(k, sequence.image(k))
        if progress is not None:
            progress(1)
    res = run.log.result(run.tracker, sequence.name, detector_name(detector), seed, control)
    res.kp_mean = float(np.mean(run.detections)) if run.detections else 0.0
    res.extra.update({"frontend": "klt", "detections": len(run.detections), "start_frame": start})
    return res
