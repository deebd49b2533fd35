"""The one place an essential matrix is decomposed into a rotation and a translation direction.

``cv2.recoverPose(E, points1, points2, K, mask=…)`` — the overload without ``distanceThresh`` —
hides a cheirality depth limit of 50 baselines: a point farther away does not vote, and when
none votes (small baselines: hand-held footage, a slow car) OpenCV returns the first of the four
decompositions, often the rotation flipped by 180°. :func:`recover_pose` always passes
:data:`DISTANCE_THRESH` (every inlier votes); the VO core
(:func:`pixer_cv.eval.core.estimate_relative_pose`) and the label makers
(:func:`pixer_cv.data.ransac_labels.fit_geometry`) both call it.

Convention (OpenCV's): with ``points1`` in camera 1 and ``points2`` in camera 2, the returned
``(R, t)`` satisfy ``X_2 = R · X_1 + t`` (``t`` of unit length, sign fixed by cheirality).
"""
from __future__ import annotations

from typing import Optional, Tuple

import cv2
import numpy as np

DISTANCE_THRESH = 1e9
"""recoverPose's cheirality depth limit, in baselines: large enough that every inlier votes."""


def recover_pose(E: np.ndarray, points1: np.ndarray, points2: np.ndarray, K: np.ndarray,
                 mask: Optional[np.ndarray] = None,
                 distance_thresh: float = DISTANCE_THRESH) -> Tuple[np.ndarray, np.ndarray, int]:
    """Decompose ``E`` with every inlier voting.

    Args:
        E: (3, 3) essential matrix with ``x_2ᵀ E x_1 = 0`` (as ``cv2.findEssentialMat(points1,
            points2, …)`` returns it).
        points1 / points2: (M, 2) float pixel coordinates in camera 1 / camera 2.
        K: (3, 3) intrinsics of both cameras.
        mask: (M,) or (M, 1) uint8 inliers of ``E`` (non-zero = inlier), or None for all; the
            caller's array is not modified.
        distance_thresh: cheirality depth limit in baselines (default: effectively none).

    Returns:
        (R (3, 3) float64, t (3,) float64 unit direction, number of points passing cheirality).
    """
    E = np.asarray(E, dtype=np.float64)
    if E.shape != (3, 3):
        raise ValueError(f"E must be 3×3, got {E.shape}")
    p1 = np.ascontiguousarray(points1, dtype=np.float64).reshape(-1, 2)
    p2 = np.ascontiguousarray(points2, dtype=np.float64).reshape(-1, 2)
    if p1.shape != p2.shape:
        raise ValueError(f"points1 {p1.shape} and points2 {p2.shape} differ")
    # recoverPose zeroes the entries that fail cheirality in the array it gets: always hand it
    # a private copy (asarray/reshape alone return a view of a uint8 caller array).
    m = np.ones((len(p1), 1), np.uint8) if mask is None else np.asarray(mask, np.uint8).reshape(-1, 1).copy()
    if len(m) != len(p1):
        raise ValueError(f"mask has {len(m)} entries for {len(p1)} points")
    good, R, t, _, _ = cv2.recoverPose(E, p1, p2, np.asarray(K, np.float64),
                                       distanceThresh=float(distance_thresh), mask=m)
    return R.astype(np.float64), t.reshape(3).astype(np.float64), int(good)
