"""Over-detection: ask a detector for more candidates than it was configured for, and know how
many keypoints the bare detector would have returned.

The drop-in contract of :func:`pixer_cv.wrap` is *the count the client configured, chosen
better*: PIXER can only choose better keypoints if it has more candidates than the bare
detector returns. Each detector type exposes one lever (a :class:`Knob`):

* a **cap** (``ORB.nfeatures``, ``SIFT.nfeatures``, ``GFTT.maxCorners``, a learned adapter's
  ``max_keypoints``): raised to ``ceil(factor · cap)`` for the call and restored after; the bare
  count is ``min(cap, candidates)`` (ORB: its per-level quotas, :func:`orb_bare_count`);
* a **threshold** (FAST, AGAST, BRISK, AKAZE/KAZE, an uncapped SIFT): lowered to
  ``threshold / factor`` for the call and restored after; the candidates are then cut to the
  ``ceil(factor · N)`` strongest by response. The bare count N comes from the response where that
  is exact (FAST: ``response ≥ threshold`` selects exactly the bare detector's keypoints,
  measured on KITTI 06 and 7-Scenes frames) and from a second, bare ``detect`` pass otherwise
  (BRISK's and AGAST's responses do not reproduce their threshold test: up to +10 % / −28 %).

Types with no known lever (MSER, a user's own class without ``getMaxFeatures``) are not
over-detected: their candidates are their bare output (factor 1). Knobs are looked up by the
detector's type name in :data:`KNOBS`, then duck-typed (``getMaxFeatures``/``setMaxFeatures``),
then on an inner ``detector`` attribute (a detector paired with a separate extractor, such as
``pixer_cv.create("FAST")``).

The lever is changed on the caller's detector object for the duration of one call (under a
lock held by the caller) and always restored, also when the detector raises.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Optional, Sequence, Tuple

import cv2
import numpy as np

from .features import detector_name
from .registry import Registry


@dataclass(frozen=True)
class Knob:
    """One over-detection lever of a detector type.

    Attributes:
        getter / setter: method names on the detector (``"getMaxFeatures"``…).
        kind: ``"cap"`` (raised by the factor) or ``"threshold"`` (lowered by it).
        integer: the value is an int (rounded down when lowered, never below 1).
        count_by_response: threshold knobs only: the bare detector's keypoints are exactly the
            candidates with ``response ≥ threshold`` (no second pass needed).
        bare_count: cap knobs only: ``fn(detector, cap, candidates)`` → the bare count, for a
            detector whose cap is not simply ``min(cap, candidates)`` (ORB splits its cap over
            pyramid levels); default ``min(cap, len(candidates))``.
    """

    getter: str
    setter: str
    kind: str
    integer: bool = True
    count_by_response: bool = False
    bare_count: Optional[Callable[[Any, float, Sequence[cv2.KeyPoint]], int]] = None

    def __post_init__(self) -> None:
        if self.kind not in ("cap", "threshold"):
            raise ValueError(f"knob kind must be 'cap' or 'threshold', got {self.kind!r}")

    def value(self, detector: Any) -> float:
        return getattr(detector, self.getter)()

    def active(self, detector: Any) -> bool:
        """A cap of 0 or less means "unlimited" (SIFT, GFTT, AKAZE): nothing to raise."""
        try:
            return float(self.value(detector)) > 0
        except (AttributeError, TypeError, cv2.error):
            return False

    def over_value(self, current: float, factor: float) -> float:
        if self.kind == "cap":
            return int(math.ceil(current * factor)) if self.integer else current * factor
        low = current / factor
        return max(1, int(math.floor(low))) if self.integer else low


def orb_level_quotas(nfeatures: int, scale_factor: float, nlevels: int) -> list:
    """ORB's per-level keypoint quotas for ``nfeatures`` (OpenCV's geometric split: level l gets
    about ``nfeatures·(1−1/s)/(1−(1/s)^L)·(1/s)^l``, rounded, the last level the remainder),
    computed in float32 as OpenCV does."""
    f = np.float32(1.0 / scale_factor)
    per = np.float32(nfeatures * (1 - f) / (1 - np.float32(f ** nlevels)))
    quotas, total = [], 0
    for _ in range(nlevels - 1):
        quotas.append(int(np.floor(per + np.float32(0.5))))
        total += quotas[-1]
        per = np.float32(per * f)
    quotas.append(max(int(nfeatures) - total, 0))
    return quotas


def orb_bare_count(detector: Any, cap: float, candidates: Sequence[cv2.KeyPoint]) -> int:
    """ORB keeps at most its quota per pyramid level: the bare count is Σ_l min(quota_l(cap),
    candidates at level l) (a candidate's ``octave`` is its level; exact on KITTI and 7-Scenes
    frames, where ``min(cap, candidates)`` overshoots by up to 6 % when levels run short)."""
    quotas = orb_level_quotas(int(cap), float(detector.getScaleFactor()), int(detector.getNLevels()))
    per_level = np.bincount([kp.octave for kp in candidates], minlength=len(quotas))
    return int(sum(min(q, int(c)) for q, c in zip(quotas, per_level)))


CAP_MAX = Knob("getMaxFeatures", "setMaxFeatures", "cap")

KNOBS: Registry[Tuple[Knob, ...]] = Registry("over-detection knob")
KNOBS.register("ORB", (Knob("getMaxFeatures", "setMaxFeatures", "cap", bare_count=orb_bare_count),))
KNOBS.register("GFTTDetector", (CAP_MAX,))
KNOBS.register("SIFT", (Knob("getNFeatures", "setNFeatures", "cap"),
                        Knob("getContrastThreshold", "setContrastThreshold", "threshold", integer=False)))
KNOBS.register("FastFeatureDetector", (Knob("getThreshold", "setThreshold", "threshold",
                                            count_by_response=True),))
KNOBS.register("AgastFeatureDetector", (Knob("getThreshold", "setThreshold", "threshold"),))
KNOBS.register("BRISK", (Knob("getThreshold", "setThreshold", "threshold"),))
KNOBS.register("AKAZE", (Knob("getMaxPoints", "setMaxPoints", "cap"),
                         Knob("getThreshold", "setThreshold", "threshold", integer=False)))
KNOBS.register("KAZE", (Knob("getThreshold", "setThreshold", "threshold", integer=False),))


def find_knob(detector: Any, _depth: int = 0) -> Optional[Tuple[Any, Knob]]:
    """(the object whose lever to move, its :class:`Knob`) for ``detector``, or None."""
    name = type(detector).__name__
    if name in KNOBS:
        for knob in KNOBS.get(name):
            if knob.active(detector):
                return detector, knob
        return None
    if callable(getattr(type(detector), "getMaxFeatures", None)) and callable(
            getattr(type(detector), "setMaxFeatures", None)) and CAP_MAX.active(detector):
        return detector, CAP_MAX
    inner = getattr(detector, "detector", None)
    if inner is not None and inner is not detector and _depth < 3:
        return find_knob(inner, _depth + 1)
    return None


@dataclass
class Candidates:
    """What one over-detecting call returned.

    Attributes:
        keypoints: the candidates (tuple of ``cv2.KeyPoint``), in the detector's order.
        descriptors: (M, D) rows aligned with ``keypoints`` (``detectAndCompute``), else None.
        n_bare: how many keypoints the bare detector returns on this image (and mask).
        factor: the over-detection factor used (1.0 when the detector has no lever).
    """

    keypoints: Tuple[cv2.KeyPoint, ...]
    descriptors: Optional[np.ndarray]
    n_bare: int
    factor: float


def _strongest(keypoints: Sequence[cv2.KeyPoint], n: int) -> np.ndarray:
    """Indices (sorted) of the ``n`` keypoints with the highest response (ties: earlier first)."""
    resp = np.fromiter((kp.response for kp in keypoints), np.float64, len(keypoints))
    return np.sort(np.argsort(-resp, kind="stable")[:n])


def over_detect(detector: Any, method: str, image: np.ndarray, mask: Optional[np.ndarray],
                factor: float, *args: Any, call: Any = None, **kwargs: Any) -> Candidates:
    """Run ``detector.<method>(image, mask, *args, **kwargs)`` over-detecting by ``factor``.

    Args:
        detector: the caller's detector (its lever is moved for this call, then restored).
        method: ``"detect"`` or ``"detectAndCompute"``.
        image / mask: as the detector takes them (mask None or uint8 H×W).
        factor: ≥ 1; 1 runs the bare detector once.
        call: ``call(obj, method, *args, **kwargs)`` to invoke a detector method (the wrapper
            turns cv2 errors into clear ones); default plain ``getattr``.

    Returns:
        :class:`Candidates`.
    """
    invoke = call or (lambda obj, m, *a, **k: getattr(obj, m)(*a, **k))
    factor = float(factor)
    if not factor >= 1.0:
        raise ValueError(f"over-detection factor must be ≥ 1, got {factor}")
    found = find_knob(detector) if factor > 1.0 else None

    def unpack(result: Any) -> Tuple[Tuple[cv2.KeyPoint, ...], Optional[np.ndarray]]:
        if method == "detectAndCompute":
            kps, des = result
            return tuple(kps) if kps is not None else (), des
        return tuple(result) if result is not None else (), None

    if found is None:
        kps, des = unpack(invoke(detector, method, image, mask, *args, **kwargs))
        return Candidates(kps, des, len(kps), 1.0)
    target, knob = found
    if target is not detector and method == "detectAndCompute":
        return _over_detect_paired(detector, target, knob, image, mask, factor, invoke)
    with _moved(target, knob, factor) as original:
        kps, des = unpack(invoke(detector, method, image, mask, *args, **kwargs))
    if knob.kind == "cap":
        n_bare = (knob.bare_count(target, original, kps) if knob.bare_count is not None
                  else min(int(original), len(kps)))
        return Candidates(kps, des, n_bare, factor)
    n_bare = (sum(1 for kp in kps if kp.response >= original) if knob.count_by_response
              else len(_bare_detect(target, image, mask, invoke)))
    limit = int(math.ceil(factor * n_bare))
    if len(kps) > limit:
        keep = _strongest(kps, limit)
        kps = tuple(kps[i] for i in keep)
        des = None if des is None else np.ascontiguousarray(des[keep])
    return Candidates(kps, des, n_bare, factor)


@contextmanager
def _moved(target: Any, knob: Knob, factor: float) -> Iterator[float]:
    """Move ``target``'s lever by ``factor`` for the ``with`` block (yields the original value)
    and restore it after, also when the block raises."""
    original = knob.value(target)
    setter = getattr(target, knob.setter)
    setter(knob.over_value(original, factor))
    try:
        yield original
    finally:
        setter(original)


def _bare_detect(target: Any, image: np.ndarray, mask: Optional[np.ndarray], invoke: Any) -> tuple:
    """A second, bare ``detect`` pass: the exact bare keypoints of a threshold detector whose
    response does not reproduce its threshold test."""
    return tuple(invoke(target, "detect", image, mask) or ())


def _position(kp: cv2.KeyPoint) -> Tuple[float, float]:
    return round(kp.pt[0], 3), round(kp.pt[1], 3)


def _over_detect_paired(detector: Any, target: Any, knob: Knob, image: np.ndarray,
                        mask: Optional[np.ndarray], factor: float, invoke: Any) -> Candidates:
    """A detector paired with a separate extractor (``pixer_cv.create("GFTT")``): over-detect
    with the inner detector, find which candidates the bare inner detector returns, describe
    the candidates with the pair's ``compute`` (which may drop some, e.g. at the border) and
    count the bare ones among the survivors: the bare pair's ``detectAndCompute`` count."""
    with _moved(target, knob, factor) as original:
        raw = _bare_detect(target, image, mask, invoke)  # at the moved lever: the candidates
    if knob.kind == "cap":  # GFTT accepts corners strongest first and stops at the cap
        bare = raw[: int(original)]
    elif knob.count_by_response:
        bare = tuple(kp for kp in raw if kp.response >= original)
    else:
        bare = _bare_detect(target, image, mask, invoke)
    limit = int(math.ceil(factor * len(bare)))
    if len(raw) > limit:
        raw = tuple(raw[i] for i in _strongest(raw, limit))
    kps, des = invoke(detector, "compute", image, raw)
    kps = tuple(kps) if kps is not None else ()
    bare_pos = {_position(kp) for kp in bare}
    n_bare = sum(1 for kp in kps if _position(kp) in bare_pos)
    return Candidates(kps, des, n_bare, factor)


class CandidateDetector:
    """A detector returning its over-detected candidates; ``last_n_bare`` is the bare count of
    the last call. The equal-count controls of the evaluation draw from these candidates (the
    same pool PIXER chooses from) and return ``last_n_bare`` keypoints.

    Args:
        detector: a Feature2D-like detector.
        factor: over-detection factor (≥ 1).
    """

    def __init__(self, detector: Any, factor: float) -> None:
        if not float(factor) >= 1.0:
            raise ValueError(f"over-detection factor must be ≥ 1, got {factor}")
        self.detector = detector
        self.factor = float(factor)
        self.last_n_bare: Optional[int] = None

    def detect(self, image: np.ndarray, mask: Any = None) -> Tuple[cv2.KeyPoint, ...]:
        cands = over_detect(self.detector, "detect", image, mask, self.factor)
        self.last_n_bare = cands.n_bare
        return cands.keypoints

    def detectAndCompute(self, image: np.ndarray, mask: Any = None, descriptors: Any = None,
                         useProvidedKeypoints: bool = False):
        if useProvidedKeypoints:
            raise ValueError("CandidateDetector: use compute() with provided keypoints")
        cands = over_detect(self.detector, "detectAndCompute", image, mask, self.factor)
        self.last_n_bare = cands.n_bare
        return cands.keypoints, cands.descriptors

    def compute(self, image: np.ndarray, keypoints: Any, descriptors: Any = None):
        return self.detector.compute(image, keypoints, descriptors)

    def defaultNorm(self) -> int:
        return int(self.detector.defaultNorm())

    def getDefaultName(self) -> str:
        return detector_name(self.detector)
