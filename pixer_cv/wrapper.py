"""``wrap()``: a cv2-compatible Feature2D whose keypoints PIXER chooses.

What the default (policy ``auto`` = :data:`pixer_cv.policies.AUTO`) does: the detector
over-detects 1.5 × (its cap raised or its threshold lowered on a private twin,
:mod:`pixer_cv.overdetect`; the caller's detector is never changed), and the wrapper returns the
bare detector's count from those candidates, ranked by the detector's own response and taken
round-robin over 32-px cells — no network is loaded or run. PIXER's
learned choice (``policy="pixer"``, or ``weights=``) ranks the same candidates by S = P·(1−U)
over 32-px cells (:data:`pixer_cv.policies.PIXER`). Other policies (:mod:`pixer_cv.policies`): fewer keypoints (``spread:0.5,pool=1``),
an area quantile, or the paper's rule, which keeps only keypoints where F = (P ≥ p_t) ∧ (U ≤ σ_t).

Contract (same as cv2's Feature2D unless stated):
  * ``detect(image, mask=None)`` → tuple of ``cv2.KeyPoint``; ``detectAndCompute(image, mask)`` →
    (tuple of ``cv2.KeyPoint``, descriptors ndarray or ``None`` when no keypoint survives);
    ``compute`` is forwarded unchanged (it describes the keypoints *you* give it).
    List inputs (``detect([img1, img2], masks)``) give lists of results, like cv2.
  * Masks: uint8 H×W, non-zero = keep (cv2's convention). A ``bool`` mask is converted to 0/255.
    Any other dtype or a shape different from the image's H×W raises (cv2 would silently return
    wrong keypoints).
  * Pixel-centre rule: keypoint (x, y) lies in pixel (row, col) = (floor(y + 0.5), floor(x + 0.5)).
  * Every returned keypoint lies where F ∧ user-mask is non-zero, in both modes:
      - ``mode="filter"``: run the detector with the user's mask, then drop keypoints where F = 0;
      - ``mode="mask"``: pass F ∧ user-mask to the detector as its mask (then the same check).
  * Unknown attributes (``setMaxFeatures``, ``getThreshold``…) are forwarded to the wrapped detector.
  * Images: anything :mod:`pixer_cv.runtime.preprocess` accepts; if the wrapped detector then
    rejects it (cv2's ORB wants 8-bit), ``DetectorInputError`` (a ``ValueError``) is raised.
"""
from __future__ import annotations

import copy
import os
import threading
import warnings
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, List, Literal, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from .registry import Registry
from .policies import Policy, PolicyLike, apply_policy
from .protocols import PROBES, Feature2DLike, ImageOrList, KeyPoints, Mask
from .runtime.pixer import NORMALIZERS, Featureness, Pixer
from .keypoints import pick, responses
from .overdetect import Candidates, OverDetector
from .runtime.preprocess import check_image, check_mask, check_range, pixel_index

@dataclass(frozen=True)
class Mode:
    """How F reaches the wrapped detector.

    Attributes:
        detector_mask: (user mask or None, F) → the mask the detector sees.
        score_weight: Featureness → H×W float32 multiplied into a dense detector's score map
            before NMS/top-k (learned adapters only), or None.
        enforce_f: drop returned keypoints where F = 0 (the user mask is always enforced).
        concurrent: the detector does not need F, so the network may run in a worker thread
            while the detector runs (both release the GIL): the call costs about
            max(detector, network) wall time instead of their sum when a core is free.
    """

    detector_mask: Callable[[Optional[np.ndarray], np.ndarray], Optional[np.ndarray]]
    score_weight: Optional[Callable[[Featureness], np.ndarray]] = None
    enforce_f: bool = True
    concurrent: bool = False


ModeName = Literal["filter", "mask", "score", "soft-score"]
"""The registered :data:`MODES`."""

MODES: Registry[Mode] = Registry("mode")
MODES.register("filter", Mode(lambda user, feat: user, concurrent=True))
MODES.register("mask", Mode(lambda user, feat: feat if user is None else cv2.bitwise_and(user, feat)))
# Dense learned detectors: re-rank by featureness before NMS/top-k, so the keypoint budget is
# spent inside F ("score": weight = F, hard) or spread by P·(1−U) ("soft-score": no hard cut).
MODES.register("score", Mode(lambda user, feat: user,
                             lambda f: (f.mask > 0).astype(np.float32)))
MODES.register("soft-score", Mode(lambda user, feat: user,
                                  lambda f: f.prob * (1.0 - f.uncertainty), enforce_f=False))

_OWN = frozenset({"_detector", "_pixer", "_model_lock", "_mode", "_spec", "_normalize", "_local",
                  "_policy", "_concurrent", "_over"})

_COUNT_GETTERS = frozenset({"getMaxFeatures", "getNFeatures", "getMaxPoints"})
"""Getters of a detector's configured count; the wrapper reports the count *it* returns."""

_COUNT_SETTERS = frozenset({"setMaxFeatures", "setNFeatures", "setMaxPoints"})
"""Their setters: a count given to the wrapper is the count it returns (the inverse of the
getters, so ``w.setMaxFeatures(w.getMaxFeatures())`` changes nothing)."""

_WARNED: set = set()  # detector types already warned about (one warning per type and process)


def _warn_no_lever(detector: Any) -> None:
    name = type(detector).__name__
    if name in _WARNED:
        return
    _WARNED.add(name)
    warnings.warn(
        f"pixer_cv.wrap: {name} has no over-detection lever pixer_cv can move on a private copy "
        "(no known cap/threshold, or a parameter without a getter), so PIXER cannot choose "
        "among more candidates for it: with a count-preserving policy the wrapper returns the "
        "detector's own keypoints and does not run the network", UserWarning, stacklevel=3)


def source_cap(policy: Policy, count: int) -> int:
    """The detector cap whose wrapped count (``policy.target``) is ``count``: the smallest
    cap c with ``target(c) ≥ count`` (``count`` itself where the policy never reaches it, e.g.
    a budget below it). 0 (unlimited) stays 0."""
    count = int(count)
    if count <= 0:
        return count
    lo, hi = 0, max(count, 1)
    while policy.target(hi) < count and hi < (1 << 40):
        hi *= 2
    if policy.target(hi) < count:
        return count
    while lo < hi:
        mid = (lo + hi) // 2
        if policy.target(mid) >= count:
            hi = mid
        else:
            lo = mid + 1
    return lo

_Feature2D: type = getattr(cv2, "Feature2D", object)
"""What ``isinstance(wrapped, cv2.Feature2D)`` checks against. The wrapper cannot *subclass*
cv2.Feature2D: the bindings' type does not support Python subclasses (instances corrupt memory
and crash the interpreter, OpenCV 4.14), so it reports cv2.Feature2D as its ``__class__`` (as
``unittest.mock`` does for specs): Python-level type checks pass, ``type(w)`` is still
:class:`FeaturenessDetector`, and a C++ function that needs a real Feature2D pointer raises
cv2's own TypeError instead of crashing."""

_POOL: list = []  # [(pid, executor)]: one lazily created pool per process (fork-safe)
_POOL_LOCK = threading.Lock()


def _executor() -> ThreadPoolExecutor:
    with _POOL_LOCK:
        if not _POOL or _POOL[0][0] != os.getpid():
            workers = max(1, min(4, os.cpu_count() or 1))
            _POOL[:] = [(os.getpid(), ThreadPoolExecutor(workers, thread_name_prefix="pixer"))]
        return _POOL[0][1]


def _take(keypoints: Sequence[cv2.KeyPoint], ok: np.ndarray) -> Tuple[cv2.KeyPoint, ...]:
    """The keypoints where ``ok`` (bool (N,)) is True, in order, as a tuple."""
    return pick(keypoints, np.flatnonzero(ok))


class DetectorInputError(ValueError):
    """The wrapped detector raised ``cv2.error`` on an input pixer_cv itself accepts (e.g. ORB
    given a uint16 or float image): raised instead of the bare ``cv2.error`` (chained), with
    the input's shape and dtype and OpenCV's own message."""


def _call(detector: Any, method: str, *args: Any, **kwargs: Any) -> Any:
    try:
        return getattr(detector, method)(*args, **kwargs)
    except cv2.error as exc:
        image = args[0] if args else None
        desc = (f"input image of shape {getattr(image, 'shape', '?')} and dtype {getattr(image, 'dtype', '?')}")
        said = " ".join(line.strip() for line in str(exc).strip().splitlines() if line.strip()) or "cv2.error"
        raise DetectorInputError(
            f"the wrapped detector's {type(detector).__name__}.{method} raised cv2.error ({desc})"
            f"{_input_hint(image)}. OpenCV said: {said}"
        ) from exc


def _input_hint(image: Any) -> str:
    """The likely cause and its fix, for an image dtype OpenCV's detectors reject ('' otherwise)."""
    dtype = getattr(image, "dtype", None)
    if dtype is None:
        return ""
    if np.dtype(dtype).kind == "f":
        return (": OpenCV's detectors want 8-bit images — for a float image in [0, 1] pass "
                "(image * 255).round().astype(np.uint8)")
    if np.dtype(dtype) == np.uint16:
        return ": OpenCV's detectors want 8-bit images — for a 16-bit image pass (image // 257).astype(np.uint8)"
    return ""


class FeaturenessDetector:
    """A Feature2D-like detector filtered by PIXER featureness. Build it with :func:`wrap`."""

    def __init__(self, detector: Feature2DLike, pixer: Pixer, *, mode: ModeName = "filter",
                 p_t: Optional[float] = None, sigma_t: Optional[float] = None,
                 normalize: str = "none", policy: PolicyLike = None, concurrent: bool = True) -> None:
        for method in ("detect",):
            if not callable(getattr(detector, method, None)):
                raise TypeError(
                    f"wrap() needs a Feature2D-like object with a {method}() method, "
                    f"got {type(detector).__name__}"
                )
        if pixer is not None and not isinstance(pixer, Pixer):
            raise TypeError(f"model must be a pixer_cv.Pixer, got {type(pixer).__name__}")
        set_ = object.__setattr__
        set_(self, "_detector", detector)
        set_(self, "_pixer", pixer)
        set_(self, "_model_lock", threading.Lock())
        set_(self, "_mode", mode)
        spec = MODES.get(mode)
        if spec.score_weight is not None and not getattr(detector, "supports_score_weight", False):
            raise ValueError(
                f"mode={mode!r} needs a dense learned detector that accepts score_weight "
                f"(pixer_cv adapters); {type(detector).__name__} does not: use 'filter' or 'mask'"
            )
        set_(self, "_spec", spec)
        NORMALIZERS.get(normalize)
        set_(self, "_normalize", normalize)
        from .policies import auto, resolve_policy

        policy = resolve_policy(p_t, sigma_t, policy, default=auto(pixer), model=pixer)
        set_(self, "_policy", policy)
        if pixer is None and (policy.needs_maps() or policy.needs_utility() or mode != "filter"):
            self._model()  # the network is needed on every call: load it now (errors now)
        set_(self, "_local", threading.local())
        set_(self, "_concurrent", bool(concurrent) and spec.concurrent)
        over = OverDetector(detector, policy.over_detection(), policy.widens())
        set_(self, "_over", over)
        if over.factor > 1.0 and over.lever() is None:
            _warn_no_lever(detector)

    @property  # type: ignore[misc]
    def __class__(self) -> type:  # noqa: D105 - isinstance(w, cv2.Feature2D), see _Feature2D
        return _Feature2D if _Feature2D is not object else FeaturenessDetector

    # ---------------------------------------------------------------- introspection
    @property
    def detector(self) -> Feature2DLike:
        """The wrapped detector."""
        return self._detector

    @property
    def pixer(self) -> Pixer:
        """The PIXER model (the shipped one is loaded on first use when none was given)."""
        return self._model()

    def _model(self) -> Pixer:
        """The model, loading the shipped weights once (thread-safe) when none was given: a
        policy that reads no map (the default) never loads it."""
        if self._pixer is None:
            with self._model_lock:
                if self._pixer is None:
                    object.__setattr__(self, "_pixer", Pixer.from_pretrained())
        return self._pixer

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def policy(self) -> Policy:
        """The threshold policy in use (``auto`` unless thresholds or a policy were given)."""
        return self._policy

    @property
    def last_featureness(self) -> Optional[Featureness]:
        """Featureness maps of the last image processed by this thread (None before any call)."""
        return getattr(self._local, "featureness", None)

    def keypoint_featureness(self, keypoints: Sequence[cv2.KeyPoint],
                             featureness: Optional[Featureness] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Per-keypoint (P, U), each (N,) float32, from ``featureness`` or the last maps.

        Use them as weights or to order correspondences (e.g. for PROSAC) downstream.
        """
        feat = featureness if featureness is not None else self.last_featureness
        if feat is None:
            if getattr(self._local, "called", False):
                raise ValueError(
                    "the last call computed no featureness: this wrapper's policy "
                    f"({self._policy!r}) did not need the network (a response ranking, or a "
                    "detector it cannot choose for); pass featureness=wrapper.featureness(image)")
            raise ValueError("no featureness computed yet: call detect()/detectAndCompute() first")
        pts = (cv2.KeyPoint_convert(list(keypoints)).reshape(-1, 2).astype(np.float64)
               if len(keypoints) else np.zeros((0, 2)))
        prob, unc, _ = feat.at(pts)
        return prob.astype(np.float32), unc.astype(np.float32)

    # ---------------------------------------------------------------- core
    def featureness(self, image: np.ndarray) -> Featureness:
        """PIXER maps for ``image`` with this detector's thresholds (also stored as last)."""
        feat = self._compute_featureness(image)
        self._local.featureness = feat
        return feat

    def _compute_featureness(self, image: np.ndarray) -> Featureness:
        """The network's maps with this wrapper's policy applied (the one caller of a policy)."""
        return apply_policy(self._policy, self._model().featureness(image, normalize=self._normalize))

    def _detector_call(self, method: str, image: np.ndarray, det_mask: Optional[np.ndarray],
                       *args: Any, **extra: Any) -> Candidates:
        """The wrapped detector's ``method``, over-detecting by the policy's pool factor (the
        descriptors of a pair made after the selection, for the kept keypoints only)."""
        return self._over.candidates(method, image, det_mask, *args, call=_call,
                                     deferred=method == "detectAndCompute", **extra)

    def _passes_through(self) -> bool:
        """The policy keeps the bare count and the detector has no lever: nothing to choose
        (the network is not run)."""
        return self._policy.keeps_bare_count() and self._over.factor > 1.0 and self._over.lever() is None

    def _run_detector(self, method: str, image: np.ndarray, mask: Any,
                      *args: Any) -> Tuple[Candidates, Optional[np.ndarray]]:
        """Run ``method`` of the wrapped detector under F → (its candidates, keep-mask or None).

        Concurrent modes run the network in a worker thread during the detector call; the
        others compute F first and hand it to the detector (mask / score weight). A policy
        that reads neither P nor U (``spread`` ranked by response) does not run the network.
        """
        user = check_mask(mask, image)
        self._local.called = True
        if not self._policy.needs_maps() or self._passes_through():
            self._local.featureness = None
            return self._detector_call(method, image, user, *args), user
        if self._concurrent:
            future: Future = _executor().submit(self._compute_featureness, image)
            try:
                cands = self._detector_call(method, image, user, *args)
            except BaseException:
                future.cancel() or future.exception()  # do not leave the worker's error unread
                raise
            featureness = future.result()
            self._local.featureness = featureness
            return cands, user if featureness.keeps_all else self._keep_mask(user, featureness.mask)
        featureness = self.featureness(image)
        spec: Mode = self._spec
        extra = {} if spec.score_weight is None else {"score_weight": spec.score_weight(featureness)}
        if featureness.keeps_all or not spec.enforce_f:
            keep, det_mask = user, user  # F keeps everything: the detector's own path
        else:
            feat = featureness.mask
            keep, det_mask = self._keep_mask(user, feat), spec.detector_mask(user, feat)
        return self._detector_call(method, image, det_mask, *args, **extra), keep

    @staticmethod
    def _keep_mask(user: Optional[np.ndarray], feat: np.ndarray) -> np.ndarray:
        """F ∧ user mask (F alone without one)."""
        return feat if user is None else cv2.bitwise_and(user, feat)

    def _survivors(self, cands: Candidates, keep: Optional[np.ndarray],
                   shape: Tuple[int, int]) -> np.ndarray:
        """Bool (M,): inside the keep-mask, then the policy's keypoint-level selection."""
        keypoints = cands.keypoints
        ok = np.ones(len(keypoints), dtype=bool)
        self._local.last_counts = (len(keypoints), cands.n_bare)
        if len(keypoints) == 0:
            return ok
        pts = cv2.KeyPoint_convert(list(keypoints)).astype(np.float64).reshape(-1, 2)
        if keep is not None:
            rows, cols = pixel_index(pts, keep.shape)
            ok = keep[rows, cols] > 0
        if self._policy.selects() and ok.any():  # area-only policies skip it
            idx = np.nonzero(ok)[0]
            feat = self.last_featureness
            utility = None
            if feat is not None:
                prob, unc, _ = feat.at(pts[idx])
                if self._policy.needs_utility():
                    utility = feat.utility_at(pts[idx])
            else:  # a policy that reads neither P nor U
                prob = unc = np.zeros(len(idx), np.float32)
            read = cands.responses if cands.responses is not None else responses(keypoints)
            resp = read[idx].astype(np.float32)
            chosen = self._policy.select(pts[idx], prob, unc, resp, shape, n_bare=cands.n_bare,
                                         utility_at=utility)
            if chosen is not None:
                ok = np.zeros(len(keypoints), dtype=bool)
                ok[idx[chosen]] = True
        return ok

    @property
    def last_counts(self) -> Optional[Tuple[int, int]]:
        """(candidates, bare count) of the last call in this thread: how many keypoints the
        over-detecting call produced and how many the bare detector returns on that image."""
        return getattr(self._local, "last_counts", None)

    def detect(self, image: ImageOrList, mask: Union[Mask, Sequence[Mask]] = None
               ) -> Union[KeyPoints, List[KeyPoints]]:
        """Keypoints of ``image`` where F (and ``mask``) keep; lists in → lists out."""
        if isinstance(image, (list, tuple)):
            return [self.detect(img, m) for img, m in zip(image, self._masks_for(image, mask))]
        check_range(check_image(image))
        if image.shape[0] == 0 or image.shape[1] == 0:
            return ()
        cands, keep = self._run_detector("detect", image, mask)
        ok = self._survivors(cands, keep, image.shape[:2])
        return _take(cands.keypoints, ok)

    def detectAndCompute(self, image: np.ndarray, mask: Mask, descriptors: Optional[np.ndarray] = None,
                         useProvidedKeypoints: bool = False) -> Tuple[KeyPoints, Optional[np.ndarray]]:
        """(keypoints, descriptors) where F (and ``mask``) keep; descriptors None when empty."""
        if useProvidedKeypoints:
            return self._detector.detectAndCompute(image, mask, descriptors, True)
        check_range(check_image(image))
        if image.shape[0] == 0 or image.shape[1] == 0:
            return (), None
        cands, keep = self._run_detector("detectAndCompute", image, mask, descriptors)
        keypoints, desc = cands.keypoints, cands.descriptors
        ok = self._survivors(cands, keep, image.shape[:2])
        if cands.describe is not None:  # described now, the kept keypoints only
            kept = _take(keypoints, ok)
            return kept, (cands.describe(np.flatnonzero(ok)) if kept else None)
        if ok.all():
            return tuple(keypoints), desc
        kept = _take(keypoints, ok)
        if not kept or desc is None:
            return kept, None
        return kept, np.ascontiguousarray(desc[ok])

    def compute(self, image: np.ndarray, keypoints: KeyPoints, descriptors: Optional[np.ndarray] = None
                ) -> Tuple[KeyPoints, Optional[np.ndarray]]:
        """Forwarded unchanged to the wrapped detector (describes the given keypoints)."""
        return self._detector.compute(image, keypoints, descriptors)

    @staticmethod
    def _masks_for(images: Sequence[Any], masks: Any) -> Sequence[Any]:
        if masks is None:
            return [None] * len(images)
        if not isinstance(masks, (list, tuple)) or len(masks) != len(images):
            raise ValueError("masks must be None or a list with one mask per image")
        return masks

    # ---------------------------------------------------------------- Feature2D surface
    def getDefaultName(self) -> str:
        return "PIXER." + str(self._detector.getDefaultName())

    def empty(self) -> bool:
        return bool(self._detector.empty())

    def descriptorSize(self) -> int:
        return self._detector.descriptorSize()

    def descriptorType(self) -> int:
        return self._detector.descriptorType()

    def defaultNorm(self) -> int:
        return self._detector.defaultNorm()

    def read(self, *args: object) -> object:
        return self._detector.read(*args)

    def save(self, *args: object) -> object:
        return self._detector.save(*args)

    def clear(self) -> None:
        self._detector.clear()

    def write(self, *args: object) -> object:
        return self._detector.write(*args)

    # ---------------------------------------------------------------- copies
    def __copy__(self) -> "FeaturenessDetector":
        """An independent wrapper (own state, own twin) around the *same* detector and model."""
        return self._rewrap(self._detector)

    def __deepcopy__(self, memo: dict) -> "FeaturenessDetector":
        """An independent wrapper around a copy of the detector (OpenCV detectors are rebuilt
        from their parameters, :mod:`pixer_cv.twin`); the model is shared (read-only)."""
        return self._rewrap(_deep_detector(self._detector, memo))

    def __reduce_ex__(self, protocol: Any) -> Any:
        raise TypeError(
            "a pixer_cv wrapper cannot be pickled: OpenCV detectors are not picklable and the "
            "model holds native inference sessions. Wrap the detector again in the other "
            "process (pixer_cv.wrap(cv2.ORB_create(...), policy=...)); copy.copy and "
            "copy.deepcopy work within a process")

    def _rewrap(self, detector: Any) -> "FeaturenessDetector":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return FeaturenessDetector(detector, self._pixer, mode=self._mode,  # type: ignore[arg-type]
                                       normalize=self._normalize, policy=self._policy,
                                       concurrent=self._concurrent)

    def __getattr__(self, name: str) -> Any:
        if name in _OWN or name.startswith("__") or name in PROBES:
            # not yet initialised, a Python protocol probe, or a pixer_cv probe this wrapper
            # does not answer (never the user's detector's attribute of that name)
            raise AttributeError(name)
        value = getattr(self._detector, name)
        if name in _COUNT_GETTERS and callable(value) and self._policy.selects():
            policy = self._policy

            def configured_count() -> int:
                """The count the wrapped call returns for the detector's configured one."""
                n = int(value())
                return policy.target(n) if n > 0 else n

            return configured_count
        if name in _COUNT_SETTERS and callable(value) and self._policy.selects():
            policy = self._policy
            getter = getattr(self._detector, "g" + name[1:], None)

            def set_count(count: int) -> None:
                """Configure the count the wrapped call returns (the detector gets the cap
                whose wrapped count it is: :func:`source_cap`; unchanged when it already is)."""
                if callable(getter) and int(count) > 0 and policy.target(int(getter())) == int(count):
                    return
                value(source_cap(policy, count))

            return set_count
        return value

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(
            "FeaturenessDetector attributes are read-only; configure the wrapped detector "
            "through its setters (forwarded), or wrap again with other thresholds"
        )

    def __repr__(self) -> str:
        return (f"FeaturenessDetector({self._detector!r}, mode={self._mode!r}, "
                f"policy={self._policy!r}, model={self._pixer if self._pixer is not None else 'not loaded'!r})")


def _deep_detector(detector: Any, memo: dict) -> Any:
    """A deep copy of a detector: OpenCV objects rebuilt from their getters (and verified),
    pixer_cv's detector/extractor pair member by member, Python objects by ``copy.deepcopy``."""
    from .features import DetectWithDescribe
    from .twin import clone, is_opencv

    if is_opencv(detector):
        twin = clone(detector)
        if twin is None:
            raise TypeError(f"cannot deep-copy {type(detector).__name__}: OpenCV objects are "
                            "copied by their getters, and this one has parameters without one")
        return twin
    if isinstance(detector, DetectWithDescribe):
        return DetectWithDescribe(_deep_detector(detector.detector, memo),
                                  _deep_detector(detector.extractor, memo), detector.getDefaultName())
    return copy.deepcopy(detector, memo)


def wrap(detector: Feature2DLike, *, mode: ModeName = "filter", p_t: Optional[float] = None,
         sigma_t: Optional[float] = None, model: Optional[Pixer] = None, normalize: str = "none",
         policy: PolicyLike = None, concurrent: bool = True,
         weights: Optional[Union[str, "os.PathLike[str]"]] = None) -> FeaturenessDetector:
    """Wrap any cv2 Feature2D (or Feature2D-like adapter) with PIXER featureness.

    Args:
        detector: e.g. ``cv2.ORB_create()``; anything with ``detect`` (and, for descriptors,
            ``compute``/``detectAndCompute``).
        mode: "filter" (detect, then drop keypoints where F = 0), "mask" (pass F as the mask);
            for dense learned adapters also "score" (F multiplied into the score map before
            NMS/top-k) and "soft-score" (P·(1−U) multiplied in, no hard cut).
        p_t: probability threshold in [0, 1] (paper: 0). Giving p_t or sigma_t selects the
            paper's fixed rule F = (P ≥ p_t) ∧ (U ≤ σ_t) (the other defaults to 0 / 0.10).
        sigma_t: uncertainty threshold in [0, 1] (paper, KITTI: 0.10; with the shipped U
            scale it keeps only ~0.05 % of keypoints, see docs/policies.md).
        model: a :class:`~pixer_cv.Pixer`: turns PIXER on (the default policy becomes
            :func:`pixer_cv.policies.pixer` of it). None: the shipped weights, loaded only when
            the policy reads the maps (``policy="pixer"``, the paper's thresholds, …) or on the
            first :meth:`FeaturenessDetector.featureness` call.
        weights: instead of ``model``, a weight file (``.pt``/``.onnx``), e.g. from
            ``pixer-cv calibrate`` — turns PIXER on as ``model`` does; with a utility head it
            vetoes by its utility (:data:`pixer_cv.policies.AUTO_UTILITY`).
        normalize: per-image normalisation of P ("none" or "minmax").
        policy: a :mod:`pixer_cv.policies` policy or its text — ``"pixer"`` (PIXER's learned
            choice, :data:`pixer_cv.policies.PIXER`), ``"fixed:0,0.1"`` (the paper's area
            rule), ``"area-keep:0.5,score"``, ``"spread:..."`` (the grid selection:
            ``"spread:0.5"`` keeps half, ``"spread:1000"`` a budget). Default (no thresholds,
            no policy, no model): ``auto`` = :data:`pixer_cv.policies.AUTO`, the
            count-preserving no-learning spread the budget comparison's rule chose: the
            detector over-detects and wrap() returns the bare detector's count, ranked by its
            response over 32-px cells (docs/policies.md).
        concurrent: in "filter" mode, run the network in a worker thread while the detector
            runs (same results; lower latency when a second core is free). False runs them
            one after the other in the calling thread.
    """
    if model is not None and weights is not None:
        raise ValueError("give model= or weights=, not both")
    if model is None and weights is not None:
        model = Pixer.load(weights)
    return FeaturenessDetector(detector, model, mode=mode, p_t=p_t, sigma_t=sigma_t,
                               normalize=normalize, policy=policy, concurrent=concurrent)
