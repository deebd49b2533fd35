"""Named feature-type factories: ``pixer_cv.create("ORB")`` → a Feature2D-like object.

Hand-crafted types come from OpenCV (:data:`DETECTORS`); learned types are listed once in
:data:`LEARNED` (their class in ``pixer_cv.adapters``, imported on first use of that name). FAST and GFTT (Shi-Tomasi) only
detect, so — as in pySLAM's FAST_ORB / Shi-Tomasi configurations — the ``FAST`` and ``GFTT``
entries here pair them with ORB descriptors; ``FAST_RAW`` / ``GFTT_RAW`` are the bare detectors.
GFTT uses pySLAM's Shi-Tomasi settings (quality 0.01, min distance 3 px, block size 5): OpenCV's
default 3×3 block gives noisier corners (KITTI 00 first 200 frames, seed 0: ATE 0.28 m vs 0.20 m).
"""
from __future__ import annotations

import math
from typing import Any, Callable, Dict, Tuple, Union

import cv2

from .registry import Registry

DETECTORS: Registry[Callable[..., Any]] = Registry("feature type")

HANDCRAFTED = ("ORB", "SIFT", "BRISK", "FAST", "GFTT")
"""The five hand-crafted feature types of the evaluation tables (one list for tables, sweeps,
match quality and benchmarks)."""


class DetectWithDescribe:
    """A detector paired with a separate descriptor extractor, exposing the Feature2D surface.

    ``detect`` uses ``detector``; ``compute`` uses ``extractor`` (which may drop keypoints,
    as cv2 does near borders); ``detectAndCompute`` chains the two.
    """

    def __init__(self, detector: Any, extractor: Any, name: str) -> None:
        self.detector = detector
        self.extractor = extractor
        self._name = name

    def detect(self, image, mask=None):
        return self.detector.detect(image, mask)

    def compute(self, image, keypoints, descriptors=None):
        return self.extractor.compute(image, keypoints, descriptors)

    def detectAndCompute(self, image, mask, descriptors=None, useProvidedKeypoints=False):
        if useProvidedKeypoints:
            raise ValueError(f"{self._name}: use compute() with provided keypoints")
        keypoints = self.detector.detect(image, mask)
        return self.extractor.compute(image, keypoints, descriptors)

    def descriptorSize(self) -> int:
        return self.extractor.descriptorSize()

    def descriptorType(self) -> int:
        return self.extractor.descriptorType()

    def defaultNorm(self) -> int:
        return self.extractor.defaultNorm()

    def getDefaultName(self) -> str:
        return self._name

    def empty(self) -> bool:
        return False


def detector_name(detector: Any) -> str:
    """``detector.getDefaultName()``, or its type's name when it has none (or it fails)."""
    try:
        return str(detector.getDefaultName())
    except (AttributeError, TypeError, cv2.error):
        return type(detector).__name__


def _need(attr: str) -> Callable[..., Any]:
    factory = getattr(cv2, attr, None)
    if factory is None:
        raise ValueError(
            f"cv2.{attr} is not available in OpenCV {cv2.__version__}: OpenCV 5.x moved it "
            "out of the main wheel; install opencv-python-headless<5 (or opencv-contrib)"
        )
    return factory


def _orb_extractor(nfeatures: int = 2000) -> Any:
    return cv2.ORB_create(nfeatures=nfeatures)


DETECTORS.register("ORB", lambda nfeatures=2000, **kw: cv2.ORB_create(nfeatures=nfeatures, **kw))
DETECTORS.register("SIFT", lambda nfeatures=2000, **kw: cv2.SIFT_create(nfeatures=nfeatures, **kw))
DETECTORS.register("BRISK", lambda **kw: _need("BRISK_create")(**kw))
DETECTORS.register("AKAZE", lambda **kw: _need("AKAZE_create")(**kw))
DETECTORS.register("FAST_RAW", lambda threshold=20, **kw: cv2.FastFeatureDetector_create(threshold, **kw))
DETECTORS.register("ORB_FT2", lambda nfeatures=1000, fastThreshold=2, **kw: cv2.ORB_create(
    nfeatures=nfeatures, fastThreshold=fastThreshold, **kw))
"""ORB as common descriptor-matching VO client code configures it (1000 features, FAST
threshold 2)."""
DETECTORS.register("FAST25", lambda threshold=25, **kw: cv2.FastFeatureDetector_create(threshold, True, **kw))
"""FAST threshold 25 with non-max suppression, as common KLT VO client code configures it."""
DETECTORS.register(
    "GFTT_RAW", lambda nfeatures=2000, **kw: cv2.GFTTDetector_create(maxCorners=nfeatures, **kw)
)
DETECTORS.register(
    "FAST",
    lambda threshold=20, nfeatures=2000: DetectWithDescribe(
        cv2.FastFeatureDetector_create(threshold), _orb_extractor(nfeatures), "FAST+ORB"
    ),
)
DETECTORS.register(
    "GFTT",
    lambda nfeatures=2000: DetectWithDescribe(
        cv2.GFTTDetector_create(maxCorners=nfeatures, qualityLevel=0.01, minDistance=3, blockSize=5),
        _orb_extractor(nfeatures),
        "GFTT+ORB",
    ),
)

LEARNED = {"SILK": ("silk", "SilkDetector"), "XFEAT": ("xfeat", "XFeatDetector"),
           "SUPERPOINT": ("superpoint", "SuperPointDetector"), "ALIKED": ("aliked", "AlikedDetector"),
           "DISK": ("disk", "DiskDetector")}
"""Learned feature types → (module in ``pixer_cv.adapters``, class): the one registration of
each adapter. The module is imported on first use of that name only (so a broken optional
dependency of one adapter never hides another, and :func:`available` or a typo need neither
torch nor the adapters)."""


def _learned_factory(name: str) -> Callable[..., Any]:
    import importlib

    module, cls = LEARNED[name.upper()]
    return getattr(importlib.import_module(f"pixer_cv.adapters.{module}"), cls)  # ImportError as is


def create(name: str, **kwargs: Any) -> Any:
    """Create a feature type by name (case-insensitive), e.g. ``create("ORB", nfeatures=1000)``.

    Raises:
        ValueError: unknown name (the message lists :func:`available`).
        ImportError: a learned type whose optional dependency is missing (the real error).
    """
    if not isinstance(name, str):
        raise TypeError(f"feature type name must be a str, got {type(name).__name__}")
    if name.upper() in LEARNED:
        return _learned_factory(name)(**kwargs)
    if name not in DETECTORS:
        raise ValueError(f"unknown feature type {name!r}; available: {', '.join(available())}")
    return DETECTORS.get(name)(**kwargs)


def parse_spec(text: str) -> Tuple[str, Dict[str, Union[int, float]]]:
    """``"NAME[:key=value[:key=value]]"`` → (name, numeric keyword arguments of :func:`create`),
    e.g. ``"ORB:nfeatures=300"`` → ("ORB", {"nfeatures": 300}), ``"FAST:threshold=35"`` (a
    detector configured for a budget; integral values become int).

    Raises:
        ValueError: an unknown name, or an argument that is not ``key=number``.
    """
    if not isinstance(text, str):
        raise TypeError(f"detector spec must be a str, got {type(text).__name__}")
    name, *args = [p.strip() for p in text.split(":")]
    if name.upper() not in available():
        raise ValueError(f"unknown feature type {name!r}; available: {', '.join(available())}")
    kwargs: Dict[str, Union[int, float]] = {}
    for arg in args:
        key, sep, raw = arg.partition("=")
        try:
            value = float(raw)
        except ValueError:
            value = float("nan")
        if not sep or not key.strip().isidentifier() or not math.isfinite(value) or key.strip() in kwargs:
            raise ValueError(f"detector spec must look like NAME[:key=number]..., got {text!r}")
        kwargs[key.strip()] = int(value) if value == int(value) else value
    return name, kwargs


def create_spec(text: str) -> Any:
    """:func:`create` from a :func:`parse_spec` text (``"GFTT:nfeatures=150"``)."""
    name, kwargs = parse_spec(text)
    return create(name, **kwargs)


def available() -> list[str]:
    """Names accepted by :func:`create` (hand-crafted and learned; imports nothing)."""
    return sorted(set(DETECTORS.names()) | set(LEARNED))
