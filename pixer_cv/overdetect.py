"""Over-detection: ask a detector for more candidates than it was configured for, and know how
many keypoints the bare detector would have returned — one idea, one entry point
(:class:`OverDetector`).

The drop-in contract of :func:`pixer_cv.wrap` is *the count the client configured, chosen
better*: PIXER can only choose better keypoints if it has more candidates than the bare
detector returns. Each detector type exposes one lever (a :class:`Knob`):

* a **cap** (``ORB.nfeatures``, ``SIFT.nfeatures``, ``GFTT.maxCorners``, a learned adapter's
  ``max_keypoints``): raised to ``ceil(factor · cap)``; the bare count is ``min(cap, candidates)``
  (ORB: its per-level quotas, :func:`orb_bare_count`; learned adapters: a bare pass);
* a **threshold** (FAST, AGAST, BRISK, AKAZE/KAZE, an uncapped SIFT): lowered to
  ``threshold / factor``; the candidates are cut to the ``ceil(factor · N)`` strongest by
  response. The bare count N comes from the response where that is exact (FAST: ``response ≥
  threshold`` selects exactly the bare detector's keypoints, measured on KITTI 06 and 7-Scenes
  frames) and from a bare ``detect`` pass otherwise (BRISK's and AGAST's responses do not
  reproduce their threshold test: up to +10 % / −28 %).

The lever is never moved on the caller's object: it is moved on a **twin**, a private copy
(:mod:`pixer_cv.twin`) rebuilt when the original's parameters change. A cap the image never
reaches (SIFT's contrast, GFTT's quality on a low-texture frame) adds no candidate; where the
policy asks for it (``widen``, :meth:`pixer_cv.policies.Policy.widens`), a second copy, the
**widened twin**, also lowers the cap knob's ``widen`` threshold, and its candidates are used
when the first twin's fall short of ``factor`` × the bare count. Types with no lever (MSER, a
user's class without ``getMaxFeatures``, a BRISK with a custom pattern no twin reproduces) are
not over-detected: their candidates are their bare output (factor 1). Of composite objects only
pixer_cv's own detector/extractor pair (``pixer_cv.create("FAST")``) is descended into.

The path of one over-detecting ``detectAndCompute`` (:meth:`OverDetector.candidates`):

    caller's detector D ──(getters only)──► twin T (lever moved) [+ widened twin W]
    cap, e.g. ORB(2000):   T.detectAndCompute → 3000 candidates + descriptors      1 call
                           bare count = Σ_level min(quota, candidates)   (no call)
    cap, learned adapter:  T.detectAndCompute, then D.detect (bare count; the
                           network output is cached and shared)                       2 calls
    cap not reached:       + W.detectAndCompute (cut to ⌈factor·N⌉ by response)      +1 call
    threshold, FAST:       T.detectAndCompute, cut to ⌈factor·N⌉;
                           N = #(response ≥ threshold)                                 1 call
    threshold, BRISK:      T.detectAndCompute, then D.detect for N                    2 calls
    pair (GFTT + ORB):     T.detect (inner detector), [W.detect,] the cut, then the
                           pair's compute describes; N = bare keypoints that survive  2 calls
                           (for the wrapper, ``deferred``: compute's border rule says
                           which survive, compute describes the chosen ones after the
                           selection, :mod:`pixer_cv.describe`)                        2 calls
    no lever / factor 1:   D.detectAndCompute                                          1 call

``detect`` follows the same path without descriptors. :class:`OverDetector` serves the wrapper
(:meth:`~OverDetector.candidates` → :class:`Candidates`) and, as a Feature2D-like detector that
returns its candidates and records ``last_n_bare``, the equal-count controls and the label
builders that must choose from the same candidates PIXER chooses from.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Hashable, Optional, Sequence, Tuple

import cv2
import numpy as np

from .describe import defer
from .features import DetectWithDescribe, detector_name
from .keypoints import pick, responses, xy
from .registry import Registry
from .protocols import Feature2DLike, KeyPoints, Mask
from .twin import clone, is_opencv, state_key

Invoke = Callable[..., Any]
"""``call(obj, method, *args, **kwargs)``: how an over-detecting call invokes a detector method."""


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
        bare_pass: cap knobs: count the bare keypoints by a bare ``detect`` pass instead
            (learned adapters, whose twin also suppresses over a smaller radius; the pass
            reuses the twin's cached network output).
        widen: cap knobs: a threshold knob of the same detector, lowered on the **widened
            twin** (cap raised too) when the raised cap is not reached — the image has fewer
            keypoints above the threshold than the cap (SIFT's contrast, GFTT's quality on a
            low-texture indoor frame), so a cap alone adds no candidate. The bare count is
            still the twin's (every keypoint above the threshold); the widened twin's
            candidates are cut to the ``ceil(factor · N)`` strongest.
    """

    getter: str
    setter: str
    kind: str
    integer: bool = True
    count_by_response: bool = False
    bare_count: Optional[Callable[[Any, float, Sequence[cv2.KeyPoint]], int]] = None
    bare_pass: bool = False
    widen: Optional["Knob"] = None

    def __post_init__(self) -> None:
        if self.kind not in ("cap", "threshold"):
            raise ValueError(f"knob kind must be 'cap' or 'threshold', got {self.kind!r}")

    def value(self, detector: Feature2DLike) -> float:
        return getattr(detector, self.getter)()

    def active(self, detector: Feature2DLike) -> bool:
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


def orb_bare_count(detector: "cv2.ORB", cap: float, candidates: Sequence[cv2.KeyPoint]) -> int:
    """ORB keeps at most its quota per pyramid level: the bare count is Σ_l min(quota_l(cap),
    candidates at level l) (a candidate's ``octave`` is its level; exact on KITTI and 7-Scenes
    frames, where ``min(cap, candidates)`` overshoots by up to 6 % when levels run short)."""
    quotas = orb_level_quotas(int(cap), float(detector.getScaleFactor()), int(detector.getNLevels()))
    per_level = np.bincount([kp.octave for kp in candidates], minlength=len(quotas))
    return int(sum(min(q, int(c)) for q, c in zip(quotas, per_level)))


CAP_MAX = Knob("getMaxFeatures", "setMaxFeatures", "cap")
LEARNED_CAP = Knob("getMaxFeatures", "setMaxFeatures", "cap", bare_pass=True)
"""A learned adapter's lever (``max_keypoints``, and a smaller NMS radius on the twin)."""

KNOBS: Registry[Tuple[Knob, ...]] = Registry("over-detection knob")
KNOBS.register("ORB", (Knob("getMaxFeatures", "setMaxFeatures", "cap", bare_count=orb_bare_count),))
_GFTT_QUALITY = Knob("getQualityLevel", "setQualityLevel", "threshold", integer=False)
_SIFT_CONTRAST = Knob("getContrastThreshold", "setContrastThreshold", "threshold", integer=False)
KNOBS.register("GFTTDetector", (Knob("getMaxFeatures", "setMaxFeatures", "cap", widen=_GFTT_QUALITY),))
KNOBS.register("SIFT", (Knob("getNFeatures", "setNFeatures", "cap", widen=_SIFT_CONTRAST), _SIFT_CONTRAST))
KNOBS.register("FastFeatureDetector", (Knob("getThreshold", "setThreshold", "threshold",
                                            count_by_response=True),))
KNOBS.register("AgastFeatureDetector", (Knob("getThreshold", "setThreshold", "threshold"),))
KNOBS.register("BRISK", (Knob("getThreshold", "setThreshold", "threshold"),))
KNOBS.register("AKAZE", (Knob("getMaxPoints", "setMaxPoints", "cap"),
                         Knob("getThreshold", "setThreshold", "threshold", integer=False)))
KNOBS.register("KAZE", (Knob("getThreshold", "setThreshold", "threshold", integer=False),))


def find_knob(detector: Feature2DLike) -> Optional[Tuple[Feature2DLike, Knob]]:
    """(the object whose lever a twin moves, its :class:`Knob`) for ``detector``, or None.

    Looked up by type name in :data:`KNOBS`, then duck-typed (``getMaxFeatures`` and
    ``setMaxFeatures``: learned adapters, a user's own capped class). Only pixer_cv's own
    detector/extractor pair (:class:`pixer_cv.features.DetectWithDescribe`) is descended into:
    any other object is one detector, whatever its attributes."""
    if isinstance(detector, DetectWithDescribe):
        found = find_knob(detector.detector)
        return found if found is not None and found[0] is detector.detector else None
    name = type(detector).__name__
    if name in KNOBS:
        for knob in KNOBS.get(name):
            if knob.active(detector):
                return detector, knob
        return None
    if callable(getattr(type(detector), "getMaxFeatures", None)) and callable(
            getattr(type(detector), "setMaxFeatures", None)) and CAP_MAX.active(detector):
        learned = callable(getattr(type(detector), "_prepare_over_detection", None))
        return detector, LEARNED_CAP if learned else CAP_MAX
    return None


@dataclass
class Candidates:
    """What one over-detecting call returned.

    Attributes:
        keypoints: the candidates (tuple of ``cv2.KeyPoint``), in the detector's order.
        descriptors: (M, D) rows aligned with ``keypoints`` (``detectAndCompute``), else None.
        n_bare: how many keypoints the bare detector returns on this image (and mask).
        factor: the over-detection factor used (1.0 when the detector has no lever).
        describe: asked for deferred descriptors and given them (:mod:`pixer_cv.describe`):
            ``describe(indices)`` → the (K, D) rows of ``keypoints[indices]`` a describe-all
            call gives (None for K = 0); ``descriptors`` is then None.
        responses: (M,) float64 ``KeyPoint.response`` of ``keypoints`` when already read (the
            selection reuses them instead of reading M keypoints again), else None.
    """

    keypoints: Tuple[cv2.KeyPoint, ...]
    descriptors: Optional[np.ndarray]
    n_bare: int
    factor: float
    describe: Optional[Callable[[np.ndarray], Optional[np.ndarray]]] = None
    responses: Optional[np.ndarray] = None


def _strongest(keypoints: Sequence[cv2.KeyPoint], n: int, resp: Optional[np.ndarray] = None) -> np.ndarray:
    """Indices (sorted) of the ``n`` keypoints with the highest response (ties: earlier first);
    ``resp``: their :func:`responses`, when already known."""
    resp = responses(keypoints) if resp is None else resp
    return np.sort(np.argsort(-resp, kind="stable")[:n])


@dataclass(frozen=True)
class Lever:
    """A detector's lever, moved on a private twin.

    Attributes:
        target: the caller's object the knob belongs to (only ever read).
        knob: its :class:`Knob`.
        twin: the private copy of ``target`` with the lever at its over-detecting value.
        original: the lever's value on ``target`` when the twin was made.
        widened: the widened twin — a second copy with the knob's ``widen`` threshold
            lowered as well (None without one): used when ``twin`` does not reach its raised cap.
    """

    target: Any
    knob: Knob
    twin: Any
    original: float
    widened: Any = None


class OverDetector:
    """Over-detects ``detector`` by ``factor`` on private twins: the caller's object is only
    read, never changed (:mod:`pixer_cv.twin`). Safe to call from several threads (a twin is
    built under a lock when the original's parameters changed, calls themselves take none).

    Two faces: :meth:`candidates` (the wrapper: :class:`Candidates` with the bare count), and a
    Feature2D-like ``detect`` / ``detectAndCompute`` that return the candidates and record the
    bare count in ``last_n_bare`` (the equal-count controls and the label builders, which must
    choose from the candidates PIXER chooses from).

    Args:
        detector: the caller's Feature2D-like detector.
        factor: over-detection factor (≥ 1; 1 = the bare detector).
        widen: use a widened twin where the raised cap is not reached (the policy says,
            :meth:`pixer_cv.policies.Policy.widens`).
    """

    def __init__(self, detector: Feature2DLike, factor: float, widen: bool = False) -> None:
        factor = float(factor)
        if not factor >= 1.0:
            raise ValueError(f"over-detection factor must be ≥ 1, got {factor}")
        self.detector, self.factor, self.widen = detector, factor, bool(widen)
        self.last_n_bare: Optional[int] = None
        self._lock = threading.Lock()
        self._lever: Optional[Tuple[Hashable, Optional[Lever]]] = None
        self._border_checked: dict = {}  # pixer_cv.describe.border_rule_holds, by extractor and size

    # -- the Feature2D-like face (controls, labels)
    def detect(self, image: np.ndarray, mask: Mask = None) -> Tuple[cv2.KeyPoint, ...]:
        cands = self.candidates("detect", image, mask)
        self.last_n_bare = cands.n_bare
        return cands.keypoints

    def detectAndCompute(self, image: np.ndarray, mask: Mask = None, descriptors: Optional[np.ndarray] = None,
                         useProvidedKeypoints: bool = False) -> Tuple[Tuple[cv2.KeyPoint, ...], Optional[np.ndarray]]:
        if useProvidedKeypoints:
            raise ValueError("OverDetector: use compute() with provided keypoints")
        cands = self.candidates("detectAndCompute", image, mask)
        self.last_n_bare = cands.n_bare
        return cands.keypoints, cands.descriptors

    def compute(self, image: np.ndarray, keypoints: KeyPoints, descriptors: Optional[np.ndarray] = None
                ) -> Tuple[KeyPoints, Optional[np.ndarray]]:
        return self.detector.compute(image, keypoints, descriptors)

    def defaultNorm(self) -> int:
        return int(self.detector.defaultNorm())

    def getDefaultName(self) -> str:
        return detector_name(self.detector)

    def lever(self) -> Optional[Lever]:
        """The current :class:`Lever` (None when the detector has none, or factor is 1)."""
        if self.factor == 1.0:
            return None
        found = find_knob(self.detector)
        if found is None:
            return None
        target, knob = found
        key = (id(target), state_key(target))
        if key[1] is None:
            return None
        cached = self._lever
        if cached is not None and cached[0] == key:
            return cached[1]
        with self._lock:
            cached = self._lever
            if cached is None or cached[0] != key:
                self._lever = cached = (key, self._make_lever(target, knob))
        return cached[1]

    def _make_lever(self, target: Any, knob: Knob) -> Optional[Lever]:
        twin = clone(target)
        if twin is None:
            return None
        original = knob.value(target)
        getattr(twin, knob.setter)(knob.over_value(original, self.factor))
        prepare = getattr(twin, "_prepare_over_detection", None)
        if callable(prepare) and not is_opencv(twin):
            prepare(self.factor)
        if knob.value(target) != original:  # a copy that shares its state: not private
            getattr(target, knob.setter)(original)
            return None
        widened = None
        if self.widen and knob.widen is not None and knob.kind == "cap":
            widened = clone(target)
            if widened is not None:
                low = knob.widen.value(target)
                getattr(widened, knob.setter)(knob.over_value(original, self.factor))
                getattr(widened, knob.widen.setter)(knob.widen.over_value(low, self.factor))
                if knob.widen.value(target) != low:
                    getattr(target, knob.widen.setter)(low)
                    widened = None
        return Lever(target, knob, twin, original, widened)

    def candidates(self, method: str, image: np.ndarray, mask: Optional[np.ndarray], *args: Any,
                   call: Any = None, deferred: bool = False, **kwargs: Any) -> Candidates:
        """Run ``<detector>.<method>(image, mask, *args, **kwargs)`` over-detecting (the path in
        the module docstring).

        Args:
            method: ``"detect"`` or ``"detectAndCompute"``.
            image / mask: as the detector takes them (mask None or uint8 H×W).
            call: ``call(obj, method, *args, **kwargs)`` to invoke a detector method (the
                wrapper turns cv2 errors into clear ones); default plain ``getattr``.
            deferred: the caller describes only the keypoints it keeps: where the extractor
                allows it (:func:`pixer_cv.describe.defer`: a pair with ORB descriptors), the
                candidates come with ``describe`` instead of ``descriptors``.
        """
        invoke = call or (lambda obj, m, *a, **k: getattr(obj, m)(*a, **k))
        lever = self.lever()

        def unpack(result: object) -> Tuple[Tuple[cv2.KeyPoint, ...], Optional[np.ndarray]]:
            if method == "detectAndCompute":
                kps, des = result
                return tuple(kps) if kps is not None else (), des
            return tuple(result) if result is not None else (), None

        if lever is None:
            kps, des = unpack(invoke(self.detector, method, image, mask, *args, **kwargs))
            return Candidates(kps, des, len(kps), 1.0)
        if lever.target is not self.detector:
            if method == "detectAndCompute":
                return self._paired(lever, image, mask, invoke, deferred)
            kps = _bare_detect(lever.twin, image, mask, invoke)
            return self._widen(lever, self._finish(lever, kps, None, image, mask, invoke),
                               lambda: (_bare_detect(lever.widened, image, mask, invoke), None))
        kps, des = unpack(invoke(lever.twin, method, image, mask, *args, **kwargs))
        return self._widen(lever, self._finish(lever, kps, des, image, mask, invoke),
                           lambda: unpack(invoke(lever.widened, method, image, mask, *args, **kwargs)))

    def _widen(self, lever: Lever, cands: Candidates,
               widened_call: Callable[[], Tuple[Tuple[cv2.KeyPoint, ...], Optional[np.ndarray]]]) -> Candidates:
        """Where the raised cap was not reached (fewer candidates than ``factor`` × the bare
        count), the candidates of the second twin (threshold lowered too), cut to the
        ``ceil(factor · N)`` strongest; the bare count stays the first twin's."""
        limit = int(math.ceil(self.factor * cands.n_bare))
        if lever.widened is None or len(cands.keypoints) >= limit:
            return cands
        kps, des = widened_call()
        if len(kps) > limit:
            keep = _strongest(kps, limit)
            kps = pick(kps, keep)
            des = None if des is None else np.ascontiguousarray(des[keep])
        return Candidates(kps, des, cands.n_bare, self.factor)

    def _finish(self, lever: Lever, kps: Tuple[cv2.KeyPoint, ...], des: Optional[np.ndarray],
                image: np.ndarray, mask: Optional[np.ndarray], invoke: Any) -> Candidates:
        knob, original = lever.knob, lever.original
        if knob.kind == "cap":
            if knob.bare_pass:
                n_bare = len(_bare_detect(lever.target, image, mask, invoke))
            elif knob.bare_count is not None:
                n_bare = knob.bare_count(lever.target, original, kps)
            else:
                n_bare = min(int(original), len(kps))
            return Candidates(kps, des, n_bare, self.factor)
        resp = responses(kps)
        n_bare = (int(np.count_nonzero(resp >= original)) if knob.count_by_response
                  else len(_bare_detect(lever.target, image, mask, invoke)))
        limit = int(math.ceil(self.factor * n_bare))
        if len(kps) > limit:
            keep = _strongest(kps, limit, resp)
            kps, resp = pick(kps, keep), resp[keep]
            des = None if des is None else np.ascontiguousarray(des[keep])
        return Candidates(kps, des, n_bare, self.factor, responses=resp)

    def _paired(self, lever: Lever, image: np.ndarray, mask: Optional[np.ndarray],
                invoke: Any, deferred: bool = False) -> Candidates:
        """:class:`~pixer_cv.features.DetectWithDescribe` (``pixer_cv.create("GFTT")``):
        over-detect with the inner detector's twin, find which candidates the bare inner
        detector returns, describe the candidates with the pair's ``compute`` (which may drop
        some, e.g. at the border) and count the bare ones among the survivors: the bare
        pair's ``detectAndCompute`` count."""
        knob, original = lever.knob, lever.original
        raw = _bare_detect(lever.twin, image, mask, invoke)  # the twin's lever is moved
        resp = None  # the responses of raw, where already read
        if knob.kind == "cap":  # GFTT accepts corners strongest first and stops at the cap
            bare = raw[: int(original)]
        elif knob.count_by_response:
            resp = responses(raw)
            bare = pick(raw, np.flatnonzero(resp >= original))
        else:
            bare = _bare_detect(lever.target, image, mask, invoke)
        limit = int(math.ceil(self.factor * len(bare)))
        if lever.widened is not None and knob.kind == "cap" and len(raw) < limit:
            raw, resp = _bare_detect(lever.widened, image, mask, invoke), None  # the cap was not reached
        if len(raw) > limit:
            top = _strongest(raw, limit, resp)
            raw, resp = pick(raw, top), (None if resp is None else resp[top])
        later = (defer(self.detector.extractor, lambda k: invoke(self.detector, "compute", image, k),
                       image.shape[:2], raw, self._border_checked) if deferred else None)
        if later is None:
            kps, des = invoke(self.detector, "compute", image, raw)
            kps = tuple(kps) if kps is not None else ()
        else:
            kps, des = later.keypoints, None
        n_bare = int(np.count_nonzero(np.isin(_positions(kps), _positions(bare))))
        known = None  # the responses of kps, where raw's were read and kps is a known subset of raw
        if resp is not None and later is not None and later.taken is not None:
            known = resp[later.taken]
        return Candidates(kps, des, n_bare, self.factor, None if later is None else later.rows, known)


def _bare_detect(target: Any, image: np.ndarray, mask: Optional[np.ndarray], invoke: Any) -> tuple:
    """A ``detect`` pass (on a twin: the candidates; on the original: the exact bare keypoints
    of a threshold detector whose response does not reproduce its threshold test)."""
    return tuple(invoke(target, "detect", image, mask) or ())


def _positions(keypoints: Sequence[cv2.KeyPoint]) -> np.ndarray:
    """(N,) complex128 x + iy, each rounded to 3 decimals: a keypoint's identity across a
    describe call. The same values as Python's ``round(v, 3)``: a float32 coordinate times 1000
    is exact in float64, so ``np.round``'s half-to-even on it is the correctly rounded one."""
    rounded = np.round(xy(keypoints), 3)
    return rounded[:, 0] + 1j * rounded[:, 1]
