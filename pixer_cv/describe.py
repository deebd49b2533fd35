"""Describe only the chosen candidates, with the descriptors a describe-all call gives them.

A pair detector (``pixer_cv.create("FAST")``: a FAST or GFTT detector, ORB descriptors) used to
describe every over-detected candidate and then drop the ones PIXER did not choose. Where one
keypoint's descriptor depends only on that keypoint and the image, and the extractor drops a
keypoint only for lying near the image border, the wrapper can describe the chosen ones alone:
which candidates a describe-all call keeps is known without the call (:func:`defer`), and
:meth:`Deferred.rows` describes the chosen ones after the selection.

OpenCV's ORB ``compute`` on provided keypoints drops those outside the rectangle ``edgeThreshold``
px inside the image (``KeyPointsFilter::runByImageBorder``: ``b ≤ x < W − b``, ``b ≤ y < H − b``),
groups them by ``octave`` (stably) and describes each from its own patch. The cut applies only
where that rule is exact whatever the rounding of the border test — integer positions, octave
0: FAST and GFTT candidates — and after the rule was checked on this extractor and image size
(:data:`BORDER`, eight probe keypoints). Identity with describe-all:
scripts/overdetect_fingerprint.py.
"""
from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

from .keypoints import pick, xy
from .registry import Registry

Describe = Callable[[Sequence[cv2.KeyPoint]], Tuple[Any, Optional[np.ndarray]]]
"""``describe(keypoints)`` → (the keypoints it kept, their descriptor rows or None)."""

BORDER: Registry[Callable[[Any], int]] = Registry("per-keypoint describer")
"""Extractor type name → ``fn(extractor)``: its border b (px), for extractors whose descriptor
of one keypoint depends on no other keypoint and whose ``compute`` keeps an octave-0 keypoint
at integer (x, y) iff ``b ≤ x < W − b`` and ``b ≤ y < H − b``."""
BORDER.register("ORB", lambda e: int(e.getEdgeThreshold()))


def border_rule_holds(describe: Describe, shape: Tuple[int, int], b: int) -> bool:
    """Whether ``describe`` keeps exactly the probes the :data:`BORDER` rule keeps: x (then y)
    at b − 1, b, W − b − 1 and W − b, the other coordinate at the centre."""
    h, w = shape
    if h <= 2 * b + 2 or w <= 2 * b + 2:
        return False
    probes = ([cv2.KeyPoint(float(x), h / 2, 7.0) for x in (b - 1, b, w - b - 1, w - b)]
              + [cv2.KeyPoint(w / 2, float(y), 7.0) for y in (b - 1, b, h - b - 1, h - b)])
    got, _ = describe(probes)
    kept = [] if got is None else xy(tuple(got)).tolist()
    return kept == xy(tuple(probes[i] for i in (1, 2, 5, 6))).tolist()


class Deferred:
    """The candidates a describe-all call keeps, with their descriptors made on demand.

    Attributes:
        keypoints: the surviving candidates, in order (a describe-all call's keypoints).
        taken: (K,) int64 indices of ``keypoints`` among the candidates given to :func:`defer`
            (None when not known).
    """

    def __init__(self, describe: Describe, keypoints: Tuple[cv2.KeyPoint, ...],
                 taken: Optional[np.ndarray] = None) -> None:
        self._describe, self.keypoints, self.taken = describe, keypoints, taken

    def rows(self, indices: np.ndarray) -> Optional[np.ndarray]:
        """(K, D) descriptor rows of ``keypoints[indices]`` (int (K,), sorted), equal to those
        rows of a describe-all call; None for K = 0.

        Raises:
            RuntimeError: the extractor dropped or moved a keypoint (a wrong :data:`BORDER`
                entry; never a silently shifted row).
        """
        idx = np.asarray(indices, np.int64).reshape(-1)
        if idx.size == 0:
            return None
        asked = pick(self.keypoints, idx)
        got, des = self._describe(asked)
        if got is None or des is None or len(got) != idx.size or not np.array_equal(xy(tuple(got)), xy(asked)):
            raise RuntimeError("the extractor dropped or moved a keypoint its border rule keeps: "
                               "pixer_cv.describe.BORDER is wrong for it")
        return des


def defer(extractor: Any, describe: Describe, shape: Tuple[int, int],
          candidates: Tuple[cv2.KeyPoint, ...], checked: Dict[Any, bool]) -> Optional[Deferred]:
    """A :class:`Deferred` for ``candidates`` described by ``describe`` (``extractor.compute``
    on the image of ``shape`` = (H, W)), or None where the cut does not apply: an extractor not
    in :data:`BORDER`, a candidate off the integer grid or with ``octave`` ≠ 0, a rule that
    does not hold for this extractor and size. ``checked``: the caller's cache of
    :func:`border_rule_holds` by (type, border, shape)."""
    name = type(extractor).__name__
    if name not in BORDER or not candidates:
        return None
    b = BORDER.get(name)(extractor)
    pts = xy(candidates)
    if not np.array_equal(pts, np.floor(pts)):
        return None
    if np.fromiter((kp.octave for kp in candidates), np.int64, len(candidates)).any():
        return None
    key = (name, b, tuple(shape))
    if key not in checked:
        checked[key] = border_rule_holds(describe, shape, b)
    if not checked[key]:
        return None
    h, w = shape
    alive = (pts[:, 0] >= b) & (pts[:, 0] < w - b) & (pts[:, 1] >= b) & (pts[:, 1] < h - b)
    taken = np.flatnonzero(alive)
    return Deferred(describe, pick(candidates, taken), taken)
