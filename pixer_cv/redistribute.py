"""The spread as a function, for keypoints you already have (issue #46 item 7).

    import cv2, pixer_cv
    kps = cv2.FastFeatureDetector_create().detect(image)        # any detector, or a file
    kept = pixer_cv.spread(kps, 500, image.shape)                 # 500 of them, spread out
    idx = pixer_cv.spread_indices(kps, 500, image.shape)          # the same, as indices

What OpenCV 2.4's ``GridAdaptedFeatureDetector`` did and ANMS redistributions do, for keypoints
from any source: the ``n`` best (by response, or by ``scores`` — PIXER's S among them) spread
over the image by a layout of :mod:`pixer_cv.spreads`. The default layout is
:func:`pixer_cv.wrap`'s: round-robin over 32-px cells (``cell="auto"``: cells of ⌊√(H·W / n)⌋ px,
which adapt to the count). The caller's list is never changed; the kept keypoints come back in
their input order.
"""
from __future__ import annotations

from typing import Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from .spreads import LAYOUTS, auto_cell

DEFAULT_CELL = 32
"""The default layout's grid cell (px): wrap()'s default (:data:`pixer_cv.policies.AUTO`)."""


def _shape(image_shape: Sequence[int]) -> Tuple[int, int]:
    try:
        dims = tuple(image_shape)
    except TypeError:
        raise TypeError(f"image_shape must be (H, W) or (H, W, C), got {image_shape!r}") from None
    if len(dims) not in (2, 3) or not all(isinstance(d, (int, np.integer)) and not isinstance(d, bool)
                                          for d in dims) or min(int(d) for d in dims) <= 0:
        raise ValueError(f"image_shape must be (H, W) or (H, W, C) of positive integers, got {image_shape!r}")
    return int(dims[0]), int(dims[1])


def spread_indices(keypoints: Sequence[cv2.KeyPoint], n: int, image_shape: Sequence[int], *,
                   layout: str = "grid", scores: Optional[np.ndarray] = None,
                   cell: Union[int, str, None] = None) -> np.ndarray:
    """Indices (sorted ascending, int64) of the ``min(n, N)`` keypoints :func:`spread` keeps.

    Args:
        keypoints: N ``cv2.KeyPoint`` (a list or tuple; not changed).
        n: how many to keep (an integer ≥ 0).
        image_shape: (H, W) or (H, W, C) of the image the keypoints are on (``image.shape``).
        layout: ``"grid"`` (default), ``"ssc"`` or ``"quadtree"`` (:data:`pixer_cv.spreads.LAYOUTS`).
        scores: (N,) finite floats ranking the keypoints, higher first (ties: the higher
            response, then input order); None ranks by ``KeyPoint.response`` (ties: input order).
        cell: the grid's cell in px (``layout="grid"`` only); None = :data:`DEFAULT_CELL` (32);
            ``"auto"`` = ⌊√(H·W / n)⌋ (:func:`pixer_cv.spreads.auto_cell`: one cell per keypoint).
    """
    if isinstance(keypoints, np.ndarray) or not isinstance(keypoints, (list, tuple)):
        raise TypeError(f"keypoints must be a list or tuple of cv2.KeyPoint, got {type(keypoints).__name__}")
    bad = next((i for i, kp in enumerate(keypoints) if not isinstance(kp, cv2.KeyPoint)), None)
    if bad is not None:
        raise TypeError(f"keypoints[{bad}] is a {type(keypoints[bad]).__name__}, not a cv2.KeyPoint")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or int(n) < 0:
        raise ValueError(f"n must be an integer ≥ 0, got {n!r}")
    h, w = _shape(image_shape)
    if not isinstance(layout, str) or layout not in LAYOUTS or layout != layout.lower():
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS.names())}, got {layout!r}")
    auto = isinstance(cell, str) and cell == "auto"
    if cell is not None:
        if layout != "grid":
            raise ValueError(f"cell is the grid's: layout {layout!r} takes none")
        if not auto and (isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or int(cell) <= 0):
            raise ValueError(f"cell must be a positive integer (px) or 'auto', got {cell!r}")
    m, n = len(keypoints), int(n)
    resp = np.asarray([kp.response for kp in keypoints], np.float64)
    if scores is None:
        key, tie = resp, None
    else:
        key = np.asarray(scores, np.float64)
        if key.shape != (m,):
            raise ValueError(f"scores must have shape ({m},) (one per keypoint), got {key.shape}")
        if not np.all(np.isfinite(key)):
            raise ValueError("scores must be finite")
        tie = resp
    if n >= m:
        return np.arange(m, dtype=np.int64)
    if n == 0:
        return np.zeros(0, np.int64)
    pts = np.asarray([kp.pt for kp in keypoints], np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(pts)):
        raise ValueError("keypoint positions must be finite")
    side = DEFAULT_CELL if cell is None else auto_cell((h, w), n) if auto else int(cell)
    chosen = LAYOUTS.get(layout)(pts, key, n, side, tie)
    return np.sort(np.asarray(chosen).astype(np.int64, copy=False))


def spread(keypoints: Sequence[cv2.KeyPoint], n: int, image_shape: Sequence[int], *,
           layout: str = "grid", scores: Optional[np.ndarray] = None,
           cell: Union[int, str, None] = None) -> Tuple[cv2.KeyPoint, ...]:
    """The ``min(n, N)`` best of ``keypoints`` spread over the image, in their input order.

    Exactly ``min(n, N)`` keypoints (the same objects; the caller's list is not changed), chosen
    as :func:`spread_indices` says — with its arguments. Keep descriptors aligned with
    ``descriptors[spread_indices(...)]``.

    Returns:
        tuple of cv2.KeyPoint (what OpenCV's ``detect`` returns).
    """
    idx = spread_indices(keypoints, n, image_shape, layout=layout, scores=scores, cell=cell)
    return tuple(keypoints[int(i)] for i in idx)


__all__ = ["spread", "spread_indices", "DEFAULT_CELL"]
