"""Record a detector's per-frame output once, replay it for further VO runs.

Detection is deterministic, so the table's seeds and its equal-count controls (which sub-sample
the plain detector's output) can reuse one pass of detection per detector: the seeds differ only
in RANSAC, the controls only in the sub-sampling after ``detectAndCompute``. A replay reports the
recorded detection time (``detection_ms``) so :func:`~pixer_cv.eval.vo.run_vo` still charges the
frame for detection + description (+ PIXER inference).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np

from ..features import detector_name
from ..protocols import Feature2DLike, Mask, bare_count


def featureness_area_pct(detector: Feature2DLike) -> Optional[float]:
    """Kept-area percentage of ``detector.last_featureness.mask`` (None when it has none):
    how much of the image the detector's last F kept."""
    feat = getattr(detector, "last_featureness", None)
    if feat is None:
        return None
    from ..runtime.pixer import Featureness

    if isinstance(feat, Featureness):
        return 100.0 * feat.keep_fraction  # a keypoint rule's all-keep F is never built
    mask = getattr(feat, "mask", None)
    if mask is None or not np.asarray(mask).size:
        return None
    mask = np.asarray(mask)
    return 100.0 * float(np.count_nonzero(mask)) / float(mask.size)


@dataclass(frozen=True)
class _Call:
    shape: Tuple[int, ...]
    keypoints: Tuple[Any, ...]
    descriptors: Optional[np.ndarray]
    ms: float
    mask_area_pct: Optional[float]
    featureness: Optional[Tuple[np.ndarray, np.ndarray]]  # per-keypoint (P, U)
    key: Tuple[Tuple[int, ...], bytes] = ((), b"")  # image_key of the frame
    n_bare: Optional[int] = None  # the bare count of an over-detecting detector's call


class RecordingDetector:
    """Forwards to ``detector`` and records every ``detectAndCompute`` call (in order)."""

    def __init__(self, detector: Any) -> None:
        self.detector = detector
        self.calls: List[_Call] = []

    def detectAndCompute(self, image: np.ndarray, mask: Mask = None):
        t0 = time.perf_counter()
        kps, des = self.detector.detectAndCompute(image, mask)
        ms = (time.perf_counter() - t0) * 1e3
        kps = tuple(kps) if kps is not None else ()
        feat = None
        pct = featureness_area_pct(self.detector)
        last = getattr(self.detector, "last_featureness", None)
        if callable(getattr(self.detector, "keypoint_featureness", None)) and last is not None:
            feat = self.detector.keypoint_featureness(kps)
        self.last_n_bare = bare_count(self.detector)
        self.calls.append(_Call(tuple(image.shape), kps, des, ms, pct, feat, image_key(image),
                                self.last_n_bare))
        self.last_featureness = last
        return kps, des

    def keypoint_featureness(self, keypoints: Sequence[Any]):
        return self.detector.keypoint_featureness(keypoints)

    def defaultNorm(self) -> int:
        return int(self.detector.defaultNorm())

    def getDefaultName(self) -> str:
        return detector_name(self.detector)

    def replay(self) -> "ReplayDetector":
        """A detector that returns the recorded calls again, in the same order."""
        return ReplayDetector(self.calls, self.defaultNorm(), self.getDefaultName())


def record_or_replay(make: Callable[[], Any],
                     recording: Optional["RecordingDetector"]) -> Tuple[Any, "RecordingDetector"]:
    """The detector for one more VO run: a new :class:`RecordingDetector` around ``make()`` for
    the first run, a replay of ``recording`` after. Returns (detector, the recording)."""
    if recording is None:
        recording = RecordingDetector(make())
        return recording, recording
    return recording.replay(), recording


class ReplayDetector:
    """Plays back recorded ``detectAndCompute`` results; raises if a frame differs from the
    recorded one (shape or pixel content)."""

    def __init__(self, calls: List[_Call], norm: int, name: str) -> None:
        self._calls = calls
        self._norm = norm
        self._name = name
        self._i = 0
        self.detection_ms: Optional[float] = None
        self.mask_area_pct: Optional[float] = None
        self._feat: Optional[Tuple[np.ndarray, np.ndarray]] = None
        self._kps: Tuple[Any, ...] = ()
        self.last_n_bare: Optional[int] = None

    def detectAndCompute(self, image: np.ndarray, mask: Mask = None):
        if mask is not None:
            raise ValueError("a replayed detector cannot take a new mask")
        if self._i >= len(self._calls):
            raise ValueError(f"replay has only {len(self._calls)} recorded frames")
        call = self._calls[self._i]
        if tuple(image.shape) != call.shape:
            raise ValueError(f"frame {self._i}: image {image.shape} differs from the recorded {call.shape}")
        if image_key(image) != call.key:
            raise ValueError(f"frame {self._i}: the image is not the recorded frame (content differs)")
        self._i += 1
        self.detection_ms, self.mask_area_pct = call.ms, call.mask_area_pct
        self._feat, self._kps = call.featureness, call.keypoints
        self.last_n_bare = call.n_bare
        return call.keypoints, call.descriptors

    def reported_cost_ms(self) -> Optional[float]:
        """The recorded time of the last replayed call (charged instead of the replay's)."""
        return self.detection_ms

    def keypoint_featureness(self, keypoints: Sequence[Any]):
        if self._feat is None:
            raise ValueError("the recorded detector exposed no per-keypoint featureness")
        if len(keypoints) != len(self._kps) or any(a is not b for a, b in zip(keypoints, self._kps)):
            raise ValueError("replayed featureness is only available for the recorded keypoints")
        return self._feat

    def defaultNorm(self) -> int:
        return self._norm

    def getDefaultName(self) -> str:
        return self._name


def image_key(image: np.ndarray) -> Tuple[Tuple[int, ...], bytes]:
    """(shape, 16-byte BLAKE2b digest of the pixels): identifies a frame by its content."""
    data = np.ascontiguousarray(image)
    return tuple(data.shape), hashlib.blake2b(data.data, digest_size=16).digest()


class DetectionMemo:
    """Memoises ``detect(image)`` by image content, for front-ends that detect only on some
    frames (the KLT tracker re-detects when its tracks run low, and its seeds start at other
    frames, so a replay in call order would not fit).

    The first call on a frame runs the detector and records its time; later calls on the same
    pixels return the same keypoints. Either way ``detection_ms`` is the recorded time, which
    the front-end charges to the frame (as :class:`ReplayDetector` does).
    """

    def __init__(self, detector: Any) -> None:
        self.detector = detector
        self._memo: dict = {}
        self.detection_ms: Optional[float] = None
        self.mask_area_pct: Optional[float] = None
        self.last_n_bare: Optional[int] = None

    def detect(self, image: np.ndarray, mask: Mask = None) -> Tuple[Any, ...]:
        if mask is not None:
            raise ValueError("a memoised detector cannot take a mask")
        key = image_key(image)
        hit = self._memo.get(key)
        if hit is None:
            t0 = time.perf_counter()
            kps = tuple(self.detector.detect(image, None))
            ms = (time.perf_counter() - t0) * 1e3
            hit = self._memo[key] = (kps, ms, featureness_area_pct(self.detector),
                                     bare_count(self.detector))
        self.detection_ms, self.mask_area_pct, self.last_n_bare = hit[1], hit[2], hit[3]
        return hit[0]

    def reported_cost_ms(self) -> Optional[float]:
        """The recorded time of the last call's frame (charged for memoised calls too)."""
        return self.detection_ms

    def getDefaultName(self) -> str:
        return detector_name(self.detector)
