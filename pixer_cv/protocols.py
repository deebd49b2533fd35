"""What pixer_cv's detector-like objects offer each other, named (issue #29).

:class:`Feature2DLike` is the OpenCV surface every detector here has (a cv2 ``Feature2D``, a
learned adapter, ``pixer_cv.wrap(...)``, the evaluation's recording / replaying shims).
The evaluation also reads a few pixer_cv-specific facts from a detector — the *probes* below.
Each has one Protocol and one reader (``bare_count``, ``reported_cost``, ``recorded_area``):
a detector that does not offer it gives None, and the wrapper never forwards a probe name to
the user's detector (:data:`PROBES`), so a probe can only be answered by pixer_cv itself.
"""
from __future__ import annotations

from typing import Any, Optional, Protocol, Sequence, Tuple, Union, runtime_checkable

import cv2
import numpy as np

PROBES = frozenset({"last_n_bare", "reported_cost_ms", "mask_area_pct", "last_featureness",
                    "keypoint_featureness", "supports_score_weight"})
"""Attribute names that pixer_cv reads from detectors for itself: a wrapper that does not
define one says so (AttributeError) instead of asking the wrapped detector."""


@runtime_checkable
class Feature2DLike(Protocol):
    """A detector: ``detect(image, mask)`` → keypoints (describing ones also have
    ``compute``/``detectAndCompute`` and ``defaultNorm``, see :class:`Describer`)."""

    def detect(self, image: np.ndarray, mask: Optional[np.ndarray] = None) -> Sequence[cv2.KeyPoint]: ...


@runtime_checkable
class Describer(Feature2DLike, Protocol):
    """A detector that also describes (what the matching front-end needs)."""

    def detectAndCompute(self, image: np.ndarray, mask: Optional[np.ndarray]
                         ) -> Tuple[Sequence[cv2.KeyPoint], Optional[np.ndarray]]: ...

    def defaultNorm(self) -> int: ...


@runtime_checkable
class ReportsBareCount(Protocol):
    """Returns over-detected candidates and says how many the bare detector would have
    returned on the last image (:class:`pixer_cv.overdetect.OverDetector`, replays)."""

    last_n_bare: Optional[int]


@runtime_checkable
class ReportsCost(Protocol):
    """Charges a recorded cost instead of its measured time (replays of recorded detections)."""

    def reported_cost_ms(self) -> float: ...


@runtime_checkable
class RecordsArea(Protocol):
    """Carries the kept-area percentage of F recorded with its detections (replays)."""

    mask_area_pct: Optional[float]


def bare_count(detector: Any) -> Optional[int]:
    """The bare count of ``detector``'s last call, when it reports one (else None)."""
    return detector.last_n_bare if isinstance(detector, ReportsBareCount) else None


def reported_cost(detector: Any) -> Optional[float]:
    """The cost ``detector`` charges for its last call, when it reports one (else None)."""
    return float(detector.reported_cost_ms()) if isinstance(detector, ReportsCost) else None


def recorded_area(detector: Any) -> Optional[float]:
    """The kept-area percentage recorded with ``detector``'s last detections (else None)."""
    if not isinstance(detector, RecordsArea):
        return None
    value = detector.mask_area_pct
    return None if value is None else float(value)


Image = np.ndarray
"""(H, W) or (H, W, C) uint8/uint16/float image, as OpenCV takes it."""

ImageOrList = Union[np.ndarray, Sequence[np.ndarray]]
"""One image, or a list of them (the Feature2D list forms)."""

Mask = Optional[np.ndarray]
"""(H, W) uint8 mask (non-zero = detect there), or None."""

KeyPoints = Sequence[cv2.KeyPoint]
"""Keypoints as OpenCV returns them (a tuple of ``cv2.KeyPoint``)."""
