"""Utility labels without ground truth (issue #28): a keypoint is useful when its match to a
later frame is an inlier of the two-view geometry RANSAC fits between them.

For frame ``i`` and each frame offset ``g`` (one label column each), the partner is frame
``i + g``. Frame ``i``'s keypoints are matched to the partner's with the ratio test (Lowe, 0.8,
the VO's matcher); an essential matrix (intrinsics known) or a fundamental matrix (unknown) is
fitted by RANSAC at ``threshold_px``; a keypoint is labelled ``1`` when its match is an inlier,
``0`` when it matched wrongly or found no match, and ``-1`` when the pair gives no verdict (no
partner, or a fit with too few inliers: motion blur, a cut, a static pair). This is what
:mod:`pixer_cv.data.utility_labels` labels from poses, with the fitted geometry in place of
the true one — no pose is ever read.

The offsets are chosen from the footage's own motion unless given: the smallest gaps (among
:data:`GAP_LADDER`, up to ``max_gap``) at which the median displacement of inlier matches
reaches each of ``flow_px`` (on ``probe_frames`` frames spread over the footage); a later offset is
taken at the latest when the gap reaches ``max_ratio`` × the first. The defaults (10 px, 30 px) are the median flows of the GT
baselines the training labels of issue #27 use, measured on the training sequences (KITTI 06
gaps 1–2: 9–11 px; KITTI 01 gap 1–2: 31–62 px; 7-Scenes 2 cm / 5 cm: 13 / ~27 px). Footage too
short, or too static for the first step of ``flow_px`` within ``max_gap``, is refused.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..eval.two_view import recover_pose
from .utility_labels import FrameLabels

GAP_LADDER = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 30, 40, 50, 60)
"""Frame gaps tried (in order) when the offsets are chosen from the footage's motion."""


class FootageError(ValueError):
    """The footage cannot be labelled (too short, too static, too few verdicts)."""


@dataclass(frozen=True)
class RansacLabelConfig:
    """How RANSAC labels are made.

    Attributes:
        offsets: frame gaps (one label column each), or None to choose them from the motion.
        flow_px: median inlier displacement each chosen offset must reach (pixels).
        max_gap: the largest gap tried.
        ratio: Lowe ratio of the matcher; threshold_px: RANSAC threshold (pixels).
        confidence: RANSAC confidence.
        min_inliers: a pair with fewer inliers gives no verdict (−1).
        stride: label every ``stride``-th frame.
        probe_frames: frames the motion is measured on.
        min_frames: shorter footage is refused.
        max_ratio: a later offset is taken at the latest at this multiple of the first (the motion may
            stall: a car waiting, a camera held still) — the ratio of the two GT baselines the
            training labels of issue #27 used is 2–3.
        seed: OpenCV's RNG seed for RANSAC (per pair: ``seed`` + pair index).
        parallax: also record each inlier's translational parallax (issue #35): its distance
            from where the fitted rotation alone would move it (``K R K⁻¹``, R from the
            essential matrix; without intrinsics, its raw displacement) — what a keypoint tells
            about the translation (:func:`pixer_cv.data.step_labels.parallax_target`).
    """

    offsets: Optional[Tuple[int, ...]] = None
    flow_px: Tuple[float, ...] = (10.0, 30.0)
    max_gap: int = 30
    ratio: float = 0.8
    threshold_px: float = 1.0
    confidence: float = 0.999
    min_inliers: int = 15
    stride: int = 1
    probe_frames: int = 12
    min_frames: int = 20
    max_ratio: int = 3
    seed: int = 0
    parallax: bool = False

    def __post_init__(self) -> None:
        if self.offsets is not None and (not self.offsets or any(int(g) < 1 for g in self.offsets)):
            raise ValueError(f"offsets must be frame gaps >= 1, got {self.offsets}")
        if not self.flow_px or any(not float(f) > 0 for f in self.flow_px):
            raise ValueError(f"flow_px must be positive, got {self.flow_px}")
        if not 0 < float(self.ratio) <= 1 or not float(self.threshold_px) > 0 \
                or not 0 < float(self.confidence) < 1:
            raise ValueError("need 0 < ratio <= 1, threshold_px > 0, 0 < confidence < 1")
        for name in ("max_gap", "min_inliers", "stride", "probe_frames", "min_frames", "max_ratio"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    def key(self) -> str:
        """A short stable digest of the settings (cache file names)."""
        settings = asdict(self)
        if not settings["parallax"]:  # the digest of labels made before the option existed
            del settings["parallax"]
        text = json.dumps(settings, sort_keys=True)
        return hashlib.blake2b(text.encode(), digest_size=6).hexdigest()


@dataclass
class Detection:
    """One frame's keypoints: points (N, 2) float32, descriptors (N, D) or None, responses,
    sizes (N,) float32, octaves (N,) int32, shape (H, W)."""

    points: np.ndarray
    descriptors: Optional[np.ndarray]
    responses: np.ndarray
    sizes: np.ndarray
    octaves: np.ndarray
    shape: Tuple[int, int]


def detect(detector: Any, image: np.ndarray) -> Detection:
    """``detector.detectAndCompute(image, None)`` as a :class:`Detection`."""
    kps, des = detector.detectAndCompute(image, None)
    kps = list(kps) if kps is not None else []
    pts = (cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float32) if kps
           else np.zeros((0, 2), np.float32))
    return Detection(pts, des if kps else None,
                     np.asarray([k.response for k in kps], np.float32),
                     np.asarray([k.size for k in kps], np.float32),
                     np.asarray([k.octave for k in kps], np.int32), tuple(image.shape[:2]))


def fit_inliers(p: np.ndarray, q: np.ndarray, K: Optional[np.ndarray], config: RansacLabelConfig,
                seed: int) -> Optional[np.ndarray]:
    """Bool (M,) inliers of the geometry RANSAC fits to matched points ``p`` ↔ ``q`` ((M, 2)
    float64): an essential matrix with ``K``, else a fundamental matrix; None when the fit
    fails or keeps fewer than ``min_inliers``."""
    fit = fit_geometry(p, q, K, config, seed)
    return None if fit is None else fit[0]


def fit_geometry(p: np.ndarray, q: np.ndarray, K: Optional[np.ndarray], config: RansacLabelConfig,
                 seed: int) -> Optional[Tuple[np.ndarray, Optional[np.ndarray]]]:
    """(inliers (M,) bool, R (3, 3) with ``X_q = R · X_p + t`` or None without ``K``) of the
    geometry RANSAC fits to ``p`` ↔ ``q``; None as :func:`fit_inliers`."""
    if len(p) < max(8, int(config.min_inliers)):
        return None
    cv2.setRNGSeed(int(seed))
    E = None
    if K is not None:
        E, mask = cv2.findEssentialMat(p, q, np.asarray(K, np.float64), method=cv2.USAC_DEFAULT,
                                       prob=float(config.confidence), threshold=float(config.threshold_px))
    else:
        _, mask = cv2.findFundamentalMat(p, q, cv2.USAC_DEFAULT, float(config.threshold_px),
                                         float(config.confidence))
    if mask is None or mask.shape[0] != len(p):  # degenerate input, or several solutions stacked
        return None
    inl = mask.reshape(-1).astype(bool)
    if int(inl.sum()) < int(config.min_inliers):
        return None
    R = None
    if E is not None and config.parallax and E.shape == (3, 3):
        R, _, _ = recover_pose(E, p, q, np.asarray(K, np.float64), mask)
    return inl, R


def _match(matcher: Any, a: Detection, b: Detection, ratio: float) -> Tuple[np.ndarray, np.ndarray]:
    from ..eval.matching import ratio_test_match

    return ratio_test_match(matcher, a.descriptors, b.descriptors, float(ratio))


def median_flow(matcher: Any, a: Detection, b: Detection, K: Optional[np.ndarray],
                config: RansacLabelConfig, seed: int) -> float:
    """Median displacement (px) of the RANSAC-inlier matches of ``a`` → ``b`` (NaN: no fit)."""
    qi, ti = _match(matcher, a, b, config.ratio)
    if not len(qi):
        return float("nan")
    p, q = a.points[qi].astype(np.float64), b.points[ti].astype(np.float64)
    inl = fit_inliers(p, q, K, config, seed)
    if inl is None:
        return float("nan")
    return float(np.median(np.linalg.norm(p[inl] - q[inl], axis=1)))


def choose_offsets(n_frames: int, detection: Callable[[int], Detection], matcher: Any,
                   K: Optional[np.ndarray], config: RansacLabelConfig) -> Tuple[Tuple[int, ...], Dict[int, float]]:
    """The label offsets (see the module docstring) and the measured median flow per gap tried.

    Raises:
        FootageError: the footage is too static for ``flow_px[0]`` within ``max_gap`` frames.
    """
    gaps = [g for g in GAP_LADDER if g <= min(int(config.max_gap), n_frames - 1)]
    if not gaps:
        raise FootageError(f"{n_frames} frames: too short to pair frames")
    flows: Dict[int, float] = {}
    chosen: List[int] = []
    for g in gaps:
        starts = np.unique(np.linspace(0, n_frames - 1 - g, int(config.probe_frames)).round().astype(int))
        vals = [median_flow(matcher, detection(int(i)), detection(int(i) + g), K, config,
                            config.seed + int(i) * 1000 + g) for i in starts]
        vals = [v for v in vals if np.isfinite(v)]
        flows[g] = float(np.median(vals)) if vals else float("nan")
        reached = np.isfinite(flows[g]) and flows[g] >= float(config.flow_px[len(chosen)])
        if reached or (chosen and g >= int(config.max_ratio) * chosen[0]):
            chosen.append(g)  # one gap per offset: the next offset needs a larger gap
        if len(chosen) == len(config.flow_px):
            break
    if not chosen:
        measured = ", ".join(f"gap {g}: {v:.1f} px" for g, v in flows.items())
        raise FootageError(
            f"too static to label: the median keypoint motion never reaches {config.flow_px[0]:g} px "
            f"within {gaps[-1]} frames ({measured}); record with more camera motion, or give "
            "longer offsets (--offsets) / a larger --max-gap")
    return tuple(chosen), flows


def label_footage(footage: Any, detector: Any, config: RansacLabelConfig = RansacLabelConfig(),
                  progress: Optional[Callable[[int], None]] = None,
                  done: Sequence[FrameLabels] = (),
                  checkpoint: Optional[Callable[[List[FrameLabels], Tuple[int, ...]], None]] = None,
                  checkpoint_every: int = 10) -> Tuple[List[FrameLabels], Dict[str, Any]]:
    """Label ``detector``'s keypoints on every ``config.stride``-th frame of ``footage``.

    Args:
        footage: anything with ``len()``, ``image(i)`` and ``K`` ((3, 3) or None) —
            :class:`pixer_cv.data.footage.Footage`. Only images and intrinsics are read.
        detector: ``detectAndCompute`` + ``defaultNorm`` (e.g. a
            :class:`pixer_cv.overdetect.OverDetector`: the candidates a policy chooses from).
        config: :class:`RansacLabelConfig`.
        progress: called with 1 after each labelled frame.
        done: frames an interrupted run finished (with ``config.offsets`` set to its offsets):
            kept as they are, the rest labelled. On KeyboardInterrupt the exception carries
            ``labelled`` (the frames finished so far) and ``offsets``, so a caller can save them.
        checkpoint: called with (the frames finished so far, in frame order; the offsets) after
            every ``checkpoint_every`` newly labelled frames, so a run killed without warning
            (SIGKILL, power) loses at most that many frames.

    Returns:
        (frames, info): one :class:`FrameLabels` per labelled frame (``labels`` (N, K) int8,
        one column per offset), and {"offsets", "flow_px_by_gap", "geometry", "pairs",
        "pairs_without_verdict"}.

    Raises:
        FootageError: too short or too static (a message with what was measured).
    """
    n = len(footage)
    if n < int(config.min_frames):
        raise FootageError(f"{n} frames: too short to calibrate on (at least {config.min_frames} needed)")
    K = getattr(footage, "K", None)
    matcher = cv2.BFMatcher(int(detector.defaultNorm()), crossCheck=False)
    cache: Dict[int, Detection] = {}

    def detection(k: int) -> Detection:
        if k not in cache:
            cache[k] = detect(detector, footage.image(k))
        return cache[k]

    flows: Dict[int, float] = {}
    if config.offsets is not None:
        offsets = tuple(int(g) for g in config.offsets)
    else:
        offsets, flows = choose_offsets(n, detection, matcher, K, config)
        cache.clear()
    out: List[FrameLabels] = list(done)
    finished = {int(f.frame) for f in done}
    if int(checkpoint_every) < 1:
        raise ValueError(f"checkpoint_every must be >= 1, got {checkpoint_every}")
    new_frames = [0]

    def tick(k: int) -> None:
        new_frames[0] += k
        if checkpoint is not None and new_frames[0] % int(checkpoint_every) == 0:
            checkpoint(sorted(out, key=lambda f: f.frame), offsets)
        if progress is not None:
            progress(k)

    try:
        _label_frames(range(0, n - 1, int(config.stride)), finished, detection, matcher, K, offsets,
                      n, config, out, tick, cache)
    except KeyboardInterrupt as exc:
        exc.labelled, exc.offsets = sorted(out, key=lambda f: f.frame), offsets  # type: ignore[attr-defined]
        raise
    out.sort(key=lambda f: f.frame)
    pairs = sum(1 for f in out for g in offsets if f.frame + int(g) < n)
    without = sum(1 for f in out for c, g in enumerate(offsets) if f.frame + int(g) < n and f.partners[c] < 0)
    info = {"offsets": list(offsets), "flow_px_by_gap": {str(g): round(v, 2) for g, v in flows.items()},
            "geometry": "essential matrix (intrinsics known)" if K is not None
            else "fundamental matrix (no intrinsics)", "pairs": pairs, "pairs_without_verdict": without}
    return out, info


def inlier_parallax(p: np.ndarray, q: np.ndarray, K: Optional[np.ndarray], R: Optional[np.ndarray]) -> np.ndarray:
    """(M,) translational parallax (px) of inlier matches ``p`` → ``q``: the distance from
    where the fitted rotation alone moves ``p`` (:func:`pixer_cv.data.step_labels.translational_parallax`),
    or the raw displacement without intrinsics or a rotation."""
    if K is None or R is None:
        return np.linalg.norm(np.asarray(q, np.float64) - np.asarray(p, np.float64), axis=1)
    from .step_labels import translational_parallax

    return translational_parallax(p, q, K, R)


def _label_frames(frames: Sequence[int], finished: set, detection: Callable[[int], Detection], matcher: Any,
                  K: Optional[np.ndarray], offsets: Tuple[int, ...], n: int, config: RansacLabelConfig,
                  out: List[FrameLabels], progress: Optional[Callable[[int], None]],
                  cache: Dict[int, Detection]) -> None:
    """Label each frame of ``frames`` not in ``finished``, appending to ``out``."""
    for i in frames:
        if i in finished:
            continue
        a = detection(i)
        labels = np.full((len(a.points), len(offsets)), -1, np.int8)
        partners = np.full(len(offsets), -1, np.int32)
        parallax = np.zeros((len(a.points), len(offsets)), np.float32) if config.parallax else None
        for c, g in enumerate(offsets):
            j = i + int(g)
            if j >= n:
                continue
            qi, ti = _match(matcher, a, detection(j), config.ratio)
            fit = None
            if len(qi):
                p, q = a.points[qi].astype(np.float64), detection(j).points[ti].astype(np.float64)
                fit = fit_geometry(p, q, K, config, config.seed + i * 1000 + int(g))
            if fit is None:
                continue
            inl, R = fit
            partners[c] = j
            labels[:, c] = 0
            labels[qi[inl], c] = 1
            if parallax is not None:
                parallax[qi[inl], c] = inlier_parallax(p[inl], q[inl], K, R)
        for stale in [k for k in cache if k <= i]:
            del cache[stale]
        out.append(FrameLabels(frame=i, points=a.points, responses=a.responses, sizes=a.sizes,
                               octaves=a.octaves, labels=labels, partners=partners, shape=a.shape,
                               extra={} if parallax is None else {"parallax": parallax}))
        if progress is not None:
            progress(1)
