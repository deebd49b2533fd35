"""Keypoint tuples as arrays, without a Python loop per keypoint where OpenCV offers one."""
from __future__ import annotations

from operator import itemgetter
from typing import Sequence, Tuple

import cv2
import numpy as np


def responses(keypoints: Sequence[cv2.KeyPoint]) -> np.ndarray:
    """(N,) float64: each keypoint's ``response`` (float32 values, exact in float64)."""
    return np.fromiter((kp.response for kp in keypoints), np.float64, len(keypoints))


def pick(keypoints: Sequence[cv2.KeyPoint], indices: np.ndarray) -> Tuple[cv2.KeyPoint, ...]:
    """The keypoints at ``indices`` (int (K,), in that order) as a tuple, without a Python loop."""
    idx = np.asarray(indices).reshape(-1).tolist()
    if not idx:
        return ()
    got = itemgetter(*idx)(keypoints)
    return (got,) if len(idx) == 1 else got


def xy(keypoints: Sequence[cv2.KeyPoint]) -> np.ndarray:
    """(N, 2) float64 (x, y) of the keypoints (float32 values, exact in float64)."""
    if not keypoints:
        return np.zeros((0, 2), np.float64)
    return cv2.KeyPoint_convert(list(keypoints)).reshape(-1, 2).astype(np.float64)
