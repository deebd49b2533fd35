"""Private twins of a caller's detector: the object :mod:`pixer_cv.overdetect` moves a lever on.

``wrap()`` never changes the caller's detector (not after a call, not during one seen from
another thread, not when two wrappers share it). To over-detect it asks a *twin*: a private
copy with the same parameters, whose lever is set once to the over-detecting value.

* OpenCV detectors (``type(d).__module__ == "cv2"``) are rebuilt from their getters by their
  type's factory (:data:`CLONERS`), then **verified**: the twin must return exactly the
  original's keypoints on a fixed probe image, else the type is treated as having no lever
  (a parameter without a getter, e.g. a custom BRISK pattern, would make them differ).
* pixer_cv's learned adapters are shallow-copied (``copy.copy``: the network and the dense-map
  cache are shared, read-only; the parameters are the copy's own).
* Any other Python object (a user's class with ``getMaxFeatures``/``setMaxFeatures``) is
  deep-copied, and only when its whole state is plain data (:func:`plain_key`: numbers,
  strings, arrays, containers of them): then the twin shares nothing with the caller's
  object, and a change to any of its values (a threshold in a dict included) is seen by the
  key. A state that is not plain data gets no twin, hence no lever (and the wrapper's one
  warning), never a twin that could be stale or write into the caller's object.

A twin is keyed by the original's parameters (:func:`state_key`): a call that finds them changed
(``setMaxFeatures`` on the original, through the wrapper or not) builds a new twin.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Callable, Dict, Hashable, Iterator, Optional, Tuple

import cv2
import numpy as np

from .registry import Registry


@dataclass(frozen=True)
class Cloner:
    """How to rebuild an OpenCV detector type from its getters.

    Attributes:
        factory: the type's ``cv2.*_create``, called with the values positionally (the
            bindings' overloads of SIFT and GFTT take no keywords for their last arguments).
        params: (argument name, getter name) pairs in the factory's positional order.
        hidden: trailing positional arguments that have no getter, one tuple per value to
            try (SIFT's ``enable_precise_upscale``); the first whose twin verifies is used.
    """

    factory: Callable[..., Any]
    params: Tuple[Tuple[str, str], ...]
    hidden: Tuple[Tuple[Any, ...], ...] = ((),)

    def values(self, detector: Any) -> Dict[str, Any]:
        return {kw: getattr(detector, getter)() for kw, getter in self.params}

    def builds(self, detector: Any) -> Iterator[Any]:
        """Candidate twins, one per :attr:`hidden` variant."""
        args = tuple(self.values(detector).values())
        for extra in self.hidden:
            yield self.factory(*args, *extra)


CLONERS: Registry[Cloner] = Registry("detector cloner")


def _register(type_name: str, factory_name: str, params: Tuple[Tuple[str, str], ...],
              hidden: Tuple[Tuple[Any, ...], ...] = ((),)) -> None:
    factory = getattr(cv2, factory_name, None)
    if factory is not None:  # OpenCV 5.x has no BRISK/AKAZE/KAZE in the main wheel
        CLONERS.register(type_name, Cloner(factory, params, hidden))


_register("ORB", "ORB_create", (
    ("nfeatures", "getMaxFeatures"), ("scaleFactor", "getScaleFactor"), ("nlevels", "getNLevels"),
    ("edgeThreshold", "getEdgeThreshold"), ("firstLevel", "getFirstLevel"), ("WTA_K", "getWTA_K"),
    ("scoreType", "getScoreType"), ("patchSize", "getPatchSize"), ("fastThreshold", "getFastThreshold")))
_register("SIFT", "SIFT_create", (
    ("nfeatures", "getNFeatures"), ("nOctaveLayers", "getNOctaveLayers"),
    ("contrastThreshold", "getContrastThreshold"), ("edgeThreshold", "getEdgeThreshold"),
    ("sigma", "getSigma"), ("descriptorType", "descriptorType")),
    hidden=((False,), (True,)))  # enable_precise_upscale (7 arguments pick the right overload)
_register("FastFeatureDetector", "FastFeatureDetector_create", (
    ("threshold", "getThreshold"), ("nonmaxSuppression", "getNonmaxSuppression"), ("type", "getType")))
_register("AgastFeatureDetector", "AgastFeatureDetector_create", (
    ("threshold", "getThreshold"), ("nonmaxSuppression", "getNonmaxSuppression"), ("type", "getType")))
_register("GFTTDetector", "GFTTDetector_create", (
    ("maxCorners", "getMaxFeatures"), ("qualityLevel", "getQualityLevel"),
    ("minDistance", "getMinDistance"), ("blockSize", "getBlockSize"),
    ("gradiantSize", "getGradientSize"), ("useHarrisDetector", "getHarrisDetector"), ("k", "getK")))
_register("BRISK", "BRISK_create", (
    ("thresh", "getThreshold"), ("octaves", "getOctaves"), ("patternScale", "getPatternScale")))
_register("AKAZE", "AKAZE_create", (
    ("descriptor_type", "getDescriptorType"), ("descriptor_size", "getDescriptorSize"),
    ("descriptor_channels", "getDescriptorChannels"), ("threshold", "getThreshold"),
    ("nOctaves", "getNOctaves"), ("nOctaveLayers", "getNOctaveLayers"),
    ("diffusivity", "getDiffusivity"), ("max_points", "getMaxPoints")))
_register("KAZE", "KAZE_create", (
    ("extended", "getExtended"), ("upright", "getUpright"), ("threshold", "getThreshold"),
    ("nOctaves", "getNOctaves"), ("nOctaveLayers", "getNOctaveLayers"),
    ("diffusivity", "getDiffusivity")))


def is_opencv(detector: Any) -> bool:
    """Whether ``detector`` is an OpenCV binding object (not a Python class)."""
    return type(detector).__module__.split(".")[0] == "cv2"


_SIMPLE = (int, float, str, bytes, bool, type(None))


class _Unkeyable(Exception):
    """A value whose state cannot be summarised reliably (not plain data)."""


def plain_key(value: Any) -> Hashable:
    """A hashable summary of plain data: numbers, strings, bytes, bools, None, numpy arrays
    (dtype, shape, bytes), numpy scalars (dtype, bytes) and tuples / lists / dicts / sets of those, recursively; each
    container tagged with its type. Raises :class:`_Unkeyable` for anything else (an object
    whose state this summary would not see change)."""
    if isinstance(value, _SIMPLE):
        return (type(value).__name__, value)
    if isinstance(value, np.ndarray):
        return ("ndarray", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, np.generic) and value.dtype.kind in "biufc":  # np.int64(500), np.float32(…)
        return ("numpy", value.dtype.str, value.tobytes())
    if isinstance(value, (tuple, list)):
        return (type(value).__name__,) + tuple(plain_key(v) for v in value)
    if isinstance(value, dict):
        return ("dict",) + tuple(sorted(((plain_key(k), plain_key(v)) for k, v in value.items()), key=repr))
    if isinstance(value, (set, frozenset)):
        return (type(value).__name__,) + tuple(sorted((plain_key(v) for v in value), key=repr))
    raise _Unkeyable(type(value).__name__)


def is_learned_adapter(detector: Any) -> bool:
    """pixer_cv's own learned adapters (:class:`pixer_cv.adapters.base.LearnedFeature2D`):
    their parameters are simple attributes by construction; the network is shared, read-only."""
    return callable(getattr(type(detector), "_prepare_over_detection", None))


def state_key(detector: Any) -> Optional[Hashable]:
    """A hashable summary of ``detector``'s parameters; None when they cannot be read reliably.

    OpenCV types: their cloner's getter values. pixer_cv's learned adapters: their simple
    attributes (the network and caches are not parameters). Any other Python object: every
    attribute in ``vars(detector)`` as plain data (:func:`plain_key`), plus
    ``getMaxFeatures()``; an attribute that is not plain data (an OpenCV object, a model, a
    file) makes the state unkeyable — such a detector gets no lever rather than a stale twin."""
    name = type(detector).__name__
    try:
        if is_opencv(detector):
            if name not in CLONERS:
                return None
            return (name,) + tuple(sorted(CLONERS.get(name).values(detector).items()))
        if is_learned_adapter(detector):
            attrs = tuple(sorted((k, v) for k, v in vars(detector).items() if isinstance(v, _SIMPLE)))
        else:
            attrs = plain_key(dict(vars(detector)))
        getter = getattr(detector, "getMaxFeatures", None)
        return (name, attrs, plain_key(getter()) if callable(getter) else None)
    except (AttributeError, TypeError, cv2.error, _Unkeyable):
        return None


def _probe_image() -> np.ndarray:
    """A fixed 160×160 uint8 image with corners, edges and blobs at several scales."""
    rng = np.random.default_rng(12345)
    img = cv2.resize(rng.integers(0, 256, (20, 20), dtype=np.uint8), (160, 160),
                     interpolation=cv2.INTER_NEAREST)
    img = cv2.GaussianBlur(img, (3, 3), 0)
    cv2.circle(img, (80, 80), 30, 255, -1)
    cv2.rectangle(img, (20, 20), (60, 50), 0, -1)
    return img


_PROBE = _probe_image()


def _same_keypoints(a: Any, b: Any) -> bool:
    """Same keypoints as sets (multi-threaded detectors such as SIFT may order them differently)."""
    def key(kps: Any) -> list:
        return sorted((p.pt, p.size, p.octave, p.angle) for p in (kps or ()))
    return key(a) == key(b)


def clone(detector: Any) -> Optional[Any]:
    """A private copy of ``detector`` with the same parameters and the same output, or None
    when none can be made (unknown OpenCV type, a parameter without a getter, a Python object
    that ``copy.copy`` refuses)."""
    if is_opencv(detector):
        name = type(detector).__name__
        if name not in CLONERS:
            return None
        cloner = CLONERS.get(name)
        try:
            reference = detector.detect(_PROBE, None)
            for twin in cloner.builds(detector):
                if _same_keypoints(twin.detect(_PROBE, None), reference):
                    return twin
        except (AttributeError, TypeError, cv2.error):
            return None
        return None
    if not is_learned_adapter(detector) and state_key(detector) is None:
        return None  # its state is not plain data: a copy could share it with the caller
    try:
        # learned adapters: a shallow copy (shared network and dense-map cache, own
        # parameters); any other Python object: a deep copy of its plain-data state, so that
        # moving the copy's lever writes nothing the caller's object holds
        return copy.copy(detector) if is_learned_adapter(detector) else copy.deepcopy(detector)
    except Exception:  # noqa: BLE001 - any refusal means: no twin
        return None
