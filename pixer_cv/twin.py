"""Private twins of a caller's detector: the object :mod:`pixer_cv.overdetect` moves a lever on.

``wrap()`` never changes the caller's detector (not after a call, not during one seen from
another thread, not when two wrappers share it). To over-detect it asks a *twin*: a private
copy with the same parameters, whose lever is set once to the over-detecting value.

* OpenCV detectors (``type(d).__module__ == "cv2"``) are rebuilt from their getters by their
  type's factory (:data:`CLONERS`), then **verified**: the twin must return exactly the
  original's keypoints on a fixed probe image, else the type is treated as having no lever
  (a parameter without a getter, e.g. a custom BRISK pattern, would make them differ).
* Python objects (learned adapters, a user's class with ``getMaxFeatures``/``setMaxFeatures``)
  are shallow-copied (``copy.copy``; the network is shared, read-only); after the twin's
  lever is moved the original's value is checked unchanged.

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


_SIMPLE = (int, float, str, bool, type(None))


def state_key(detector: Any) -> Optional[Hashable]:
    """A hashable summary of ``detector``'s parameters; None when they cannot be read.

    OpenCV types: their cloner's getter values. Python objects: the simple-valued (number,
    string, bool, None) attributes of ``vars(detector)``, plus ``getMaxFeatures()`` if any."""
    name = type(detector).__name__
    try:
        if is_opencv(detector):
            if name not in CLONERS:
                return None
            return (name,) + tuple(sorted(CLONERS.get(name).values(detector).items()))
        attrs = tuple(sorted((k, v) for k, v in vars(detector).items() if isinstance(v, _SIMPLE)))
        getter = getattr(detector, "getMaxFeatures", None)
        return (name, attrs, getter() if callable(getter) else None)
    except (AttributeError, TypeError, cv2.error):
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
    try:
        return copy.copy(detector)
    except Exception:  # noqa: BLE001 - any refusal means: no twin
        return None
