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
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Tuple

import cv2
import numpy as np

from .vo import Control, VOConfig, VOResult, check_control, detector_name, finish_result, mask_area_pct
from .vo import Tracker, apply_control, charged_ms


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


def run_klt_vo(
    sequence: Any,
    detector: Any,
    config: Optional[VOConfig] = None,
    *,
    seed: int = 0,
    control: Optional[Control] = None,
    options: KLTOptions = KLTOptions(),
    max_frames: Optional[int] = None,
    progress: Optional[Callable[[int], Any]] = None,
    **config_options: Any,
) -> VOResult:
    """Monocular VO of ``sequence`` tracking ``detector``'s keypoints with KLT.

    Args:
        sequence: a :class:`pixer_cv.data.sequences.Sequence` or a path.
        detector: anything with ``detect(image, mask)`` returning ``cv2.KeyPoint`` s (a cv2
            detector, a ``pixer_cv.features`` entry, a ``pixer_cv.wrap(...)`` detector, or a
            :class:`~pixer_cv.eval.replay.DetectionMemo`, whose recorded time is charged).
        seed: RANSAC shuffle (seed ≥ 1), random control, and the start frame
            ``seed · options.start_step``.
        control: optional equal-count control, applied to every detection.
        options: :class:`KLTOptions`.
        config: the pose core's :class:`~pixer_cv.eval.vo.VOConfig` (skip rule, RANSAC,
            estimator; its matcher fields are unused here); ``**config_options`` replace single
            fields (``estimator="usac"``), as in :func:`pixer_cv.eval.vo.run_vo`.
        max_frames: use only the first frames (before the start offset).
        progress: called with 1 after every frame.

    Returns:
        :class:`~pixer_cv.eval.vo.VOResult` over frames ``start … N−1`` (``kp_mean`` = mean
        keypoints per detection; ``extra["detections"]`` = how many detections ran).
    """
    config = (config or VOConfig()).with_options(**config_options)
    if config.order != "none":
        raise ValueError("the KLT front-end has no correspondence order: use order='none'")
    if not isinstance(options, KLTOptions):
        raise TypeError(f"options must be KLTOptions, got {type(options).__name__}")
    if not callable(getattr(detector, "detect", None)):
        raise TypeError(f"the KLT front-end needs a detector with detect(), got {type(detector).__name__}")
    if not hasattr(sequence, "image"):
        from ..data.sequences import load_sequence

        sequence = load_sequence(sequence)
    sequence = sequence.head(max_frames)
    start = int(seed) * int(options.start_step)
    if start > len(sequence) - 2:
        raise ValueError(f"seed {seed} starts at frame {start}, but the sequence has only "
                         f"{len(sequence)} frames (lower the seeds or start_step)")
    sequence = sequence.skip(start)
    if control is not None:
        control = check_control(control)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5EED]))
    tr = Tracker(sequence.K, sequence.poses, seed, config)
    detections: List[int] = []

    def detect(image: np.ndarray) -> Tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        kps = list(detector.detect(image, None) or ())
        ms = charged_ms(detector, t0)
        if control is not None:
            kps, _ = apply_control(kps, None, control, rng, getattr(detector, "last_n_bare", None))
        pts = cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float32) if kps else np.zeros((0, 2), np.float32)
        detections.append(len(pts))
        return pts, ms

    ref_img = sequence.image(0)
    ref_pts, det_ms = detect(ref_img)
    times = [det_ms]
    n_kp, n_match, n_inl, upd = [len(ref_pts)], [0], [0], [True]
    mask_pct: List[float] = []

    def note_mask() -> None:
        pct = mask_area_pct(detector)
        if pct is not None:
            mask_pct.append(float(pct))

    note_mask()
    for k in range(1, len(sequence)):
        image = sequence.image(k)
        t0 = time.perf_counter()
        p_ref, p_cur = track(ref_img, image, ref_pts, options)
        inl, ok = tr.step(k, p_ref.astype(np.float64), p_cur.astype(np.float64))
        charged = 0.0
        lost = not ok and len(p_cur) < 5
        if ok:
            tr.set_reference(k)
            ref_img, ref_pts = image, p_cur
        elif lost:  # nothing left to track from the reference: restart from this frame
            tr.set_reference(k)
            ref_img, ref_pts = image, np.zeros((0, 2), np.float32)
        if (ok or lost) and len(ref_pts) < options.min_tracks:
            t_d = time.perf_counter()
            ref_pts, det_ms = detect(image)
            charged = det_ms - (time.perf_counter() - t_d) * 1e3  # recorded minus measured
            note_mask()
        times.append((time.perf_counter() - t0) * 1e3 + charged)
        n_kp.append(len(p_cur))
        n_match.append(len(p_cur))
        n_inl.append(inl)
        upd.append(ok)
        if progress is not None:
            progress(1)

    res = finish_result(tr, sequence.name, detector_name(detector), seed, n_kp, n_match, n_inl, times,
                  upd, control, mask_pct)
    res.kp_mean = float(np.mean(detections)) if detections else 0.0
    res.extra.update({"frontend": "klt", "detections": len(detections), "start_frame": start})
    return res
