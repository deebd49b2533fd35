"""Record a detector's per-frame output once, replay it for further VO runs.

Detection is deterministic, so the table's seeds and its equal-count controls (which sub-sample
the plain detector's output) can reuse one pass of detection per detector: the seeds differ only
in RANSAC, the controls only in the sub-sampling after ``detectAndCompute``. A replay reports the
recorded detection time (``detection_ms``) so :func:`~pixer_cv.eval.vo.run_vo` still charges the
frame for detection + description (+ PIXER inference).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class _Call:
    shape: Tuple[int, ...]
    keypoints: Tuple[Any, ...]
    descriptors: Optional[np.ndarray]
    ms: float
    mask_area_pct: Optional[float]
    featureness: Optional[Tuple[np.ndarray, np.ndarray]]  # per-keypoint (P, U)


class RecordingDetector:
    """Forwards to ``detector`` and records every ``detectAndCompute`` call (in order)."""

    def __init__(self, detector: Any) -> None:
        self.detector = detector
        self.calls: List[_Call] = []

    def detectAndCompute(self, image: np.ndarray, mask: Any = None):
        t0 = time.perf_counter()
        kps, des = self.detector.detectAndCompute(image, mask)
        ms = (time.perf_counter() - t0) * 1e3
        kps = tuple(kps) if kps is not None else ()
        pct = feat = None
        last = getattr(self.detector, "last_featureness", None)
        if last is not None and getattr(last, "mask", None) is not None and last.mask.size:
            pct = 100.0 * float(np.count_nonzero(last.mask)) / float(last.mask.size)
        if callable(getattr(self.detector, "keypoint_featureness", None)) and last is not None:
            feat = self.detector.keypoint_featureness(kps)
        self.calls.append(_Call(tuple(image.shape), kps, des, ms, pct, feat))
        self.last_featureness = last
        return kps, des

    def keypoint_featureness(self, keypoints: Sequence[Any]):
        return self.detector.keypoint_featureness(keypoints)

    def defaultNorm(self) -> int:
        return int(self.detector.defaultNorm())

    def getDefaultName(self) -> str:
        try:
            return str(self.detector.getDefaultName())
        except AttributeError:
            return type(self.detector).__name__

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
    """Plays back recorded ``detectAndCompute`` results; raises if the frames differ."""

    def __init__(self, calls: List[_Call], norm: int, name: str) -> None:
        self._calls = calls
        self._norm = norm
        self._name = name
        self._i = 0
        self.detection_ms: Optional[float] = None
        self.mask_area_pct: Optional[float] = None
        self._feat: Optional[Tuple[np.ndarray, np.ndarray]] = None
        self._kps: Tuple[Any, ...] = ()

    def detectAndCompute(self, image: np.ndarray, mask: Any = None):
        if mask is not None:
            raise ValueError("a replayed detector cannot take a new mask")
        if self._i >= len(self._calls):
            raise ValueError(f"replay has only {len(self._calls)} recorded frames")
        call = self._calls[self._i]
        if tuple(image.shape) != call.shape:
            raise ValueError(f"frame {self._i}: image {image.shape} differs from the recorded {call.shape}")
        self._i += 1
        self.detection_ms, self.mask_area_pct = call.ms, call.mask_area_pct
        self._feat, self._kps = call.featureness, call.keypoints
        return call.keypoints, call.descriptors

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
