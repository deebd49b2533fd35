"""Named feature-type factories: ``pixer_cv.create("ORB")`` → a Feature2D-like object.

Hand-crafted types come from OpenCV; learned types register themselves from
``pixer_cv.adapters`` (imported lazily on first lookup). FAST and GFTT (Shi-Tomasi) only
detect, so — as in pySLAM's FAST_ORB / Shi-Tomasi configurations — the ``FAST`` and ``GFTT``
entries here pair them with ORB descriptors; ``FAST_RAW`` / ``GFTT_RAW`` are the bare detectors.
GFTT uses pySLAM's Shi-Tomasi settings (quality 0.01, min distance 3 px, block size 5): OpenCV's
default 3×3 block gives noisier corners (KITTI 00 first 200 frames, seed 0: ATE 0.28 m vs 0.20 m).
"""
from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

import cv2
import numpy as np

from .registry import Registry

DETECTORS: Registry[Callable[..., Any]] = Registry("feature type")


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

_ADAPTERS_LOADED = False


def _load_adapters() -> None:
    global _ADAPTERS_LOADED
    if not _ADAPTERS_LOADED:
        _ADAPTERS_LOADED = True
        import importlib

        importlib.import_module("pixer_cv.adapters")


def create(name: str, **kwargs: Any) -> Any:
    """Create a feature type by name (case-insensitive), e.g. ``create("ORB", nfeatures=1000)``."""
    if name not in DETECTORS:
        _load_adapters()
    return DETECTORS.get(name)(**kwargs)


def available() -> list[str]:
    """Names accepted by :func:`create`."""
    _load_adapters()
    return DETECTORS.names()


def keypoints_to_array(keypoints: Sequence[cv2.KeyPoint]) -> np.ndarray:
    """(N, 2) float32 array of keypoint (x, y) positions (OpenCV pixel-centre convention)."""
    if len(keypoints) == 0:
        return np.zeros((0, 2), np.float32)
    return np.asarray([kp.pt for kp in keypoints], dtype=np.float32)


def describe_norm(detector: Any, default: Optional[int] = None) -> int:
    """The matcher norm to use for ``detector``'s descriptors."""
    try:
        return int(detector.defaultNorm())
    except Exception:
        if default is None:
            raise
        return default
