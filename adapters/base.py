"""Shared Feature2D-like surface for learned detectors.

Subclasses implement one array function, ``_compute_dense(grey)``: grey float32 H×W in [0, 1] →
(score map float32 H×W, dense descriptors float32 D×h×w), and say where descriptor cell i
sits (``descriptor_grid`` = (stride, offset): cell i's centre is at pixel stride·i + offset).
The dense maps of the last image are cached (keyed by a hash of the whole image), so
``detect`` followed by ``compute`` on the same image runs the network once.
The base turns them into cv2 semantics: ``detect(image, mask)`` (mask honoured, NMS radius,
border, top-k) → tuple of ``cv2.KeyPoint`` with ``response`` = score; ``compute`` →
(keypoints, float32 N×D or None); ``detectAndCompute``. Images: uint8/uint16/float grey or BGR.
``score_weight``: optional H×W float32 multiplied into the score map before NMS/top-k (used by
``pixer_cv.wrap(..., mode="score")``).
"""
from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple

import copy
import hashlib

import cv2
import numpy as np

from pixer_cv.runtime.preprocess import check_mask, to_grey_float


def nms_topk(score: np.ndarray, k: int, radius: int, border: int, threshold: float = 0.0,
             mask: Optional[np.ndarray] = None) -> np.ndarray:
    """(N, 2) int (x, y) of the ≤ k strongest local maxima (window 2·radius+1), sorted by score."""
    s = score.astype(np.float32, copy=True)
    if border > 0:
        s[:border], s[-border:], s[:, :border], s[:, -border:] = 0, 0, 0, 0
    if mask is not None:
        s[mask == 0] = 0
    if radius > 0:
        dil = cv2.dilate(s, np.ones((2 * radius + 1, 2 * radius + 1), np.uint8))
        peaks = (s >= dil) & (s > threshold)
    else:
        peaks = s > threshold
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-s[ys, xs], kind="stable")[:k]
    return np.column_stack([xs[order], ys[order]])


class LearnedFeature2D:
    """Base of all learned adapters (see module docstring)."""

    name = "Learned"
    descriptor_dim = 0
    supports_score_weight = True

    def __init__(self, *, max_keypoints: int = 2000, nms_radius: int = 4, border: int = 4,
                 threshold: float = 0.0, keypoint_size: float = 8.0) -> None:
        if max_keypoints <= 0:
            raise ValueError(f"max_keypoints must be positive, got {max_keypoints}")
        self.max_keypoints, self.nms_radius, self.border = int(max_keypoints), int(nms_radius), int(border)
        self.threshold, self.keypoint_size = float(threshold), float(keypoint_size)
        # made here, before any copy: pixer_cv.wrap()'s twin (a shallow copy) shares it, so
        # the twin's network pass serves the bare pass and the caller's own calls
        self._cache_box: list = [self._cache]

    descriptor_grid: Tuple[float, float] = (1.0, 0.0)
    _cache: tuple = (None, None, None)

    # -- to implement
    def _compute_dense(self, grey: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _descriptor_coords(self, points: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
        """Image points → the pixel frame of the descriptor grid for an image of ``shape``
        (H, W) (identity unless the network ran on a resized image). A function of the image
        only: the cached maps may have been made by a twin."""
        return points

    # -- shared
    def _dense(self, grey: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        # one cache per detector and its private over-detection twins (a shallow copy shares
        # the box): the bare pass of pixer_cv.wrap() reuses the twin's network output
        box = self.__dict__.setdefault("_cache_box", [self._cache])
        key = (grey.shape, hashlib.blake2b(grey.tobytes(), digest_size=16).digest())
        cached = box[0]
        if cached[0] != key:
            score, desc = self._compute_dense(grey)
            cached = (key, np.ascontiguousarray(score, dtype=np.float32), desc)
            box[0] = cached  # one assignment: other threads see the old or the new entry
        return cached[1], cached[2]

    def _prepare_over_detection(self, factor: float) -> None:
        """Called on a private twin whose cap :func:`pixer_cv.wrap` raised by ``factor``: a
        dense map has only so many peaks at the NMS radius, so the twin also suppresses over
        a smaller radius (⌊r / factor⌋, ≥ 1; every peak at radius r is one at a smaller radius,
        so the candidates hold the bare keypoints)."""
        if self.nms_radius > 1:
            self.nms_radius = max(1, int(self.nms_radius / float(factor)))

    def _score_map(self, grey: np.ndarray) -> np.ndarray:
        return self._dense(grey)[0]

    def _describe(self, grey: np.ndarray, points: np.ndarray) -> np.ndarray:
        stride, offset = self.descriptor_grid
        return bilinear_sample(self._dense(grey)[1], self._descriptor_coords(points, grey.shape[:2]),
                               stride, offset)

    # -- Feature2D surface
    def detect(self, image: Any, mask: Any = None, score_weight: Optional[np.ndarray] = None):
        if isinstance(image, (list, tuple)):
            masks = mask if mask is not None else [None] * len(image)
            return [self.detect(i, m) for i, m in zip(image, masks)]
        return self._detect(image, mask, score_weight)[0]

    def _detect(self, image, mask, score_weight=None) -> Tuple[tuple, Optional[np.ndarray]]:
        if isinstance(image, np.ndarray) and image.ndim >= 2 and 0 in image.shape[:2]:
            return (), None
        grey = to_grey_float(image)
        m = check_mask(mask, image)
        score = self._score_map(grey)
        if score_weight is not None:
            if score_weight.shape != score.shape:
                raise ValueError(f"score_weight has shape {score_weight.shape}, expected {score.shape}")
            score = score * score_weight
        pts = nms_topk(score, self.max_keypoints, self.nms_radius, self.border, self.threshold, m)
        kps = tuple(cv2.KeyPoint(float(x), float(y), self.keypoint_size, -1, float(score[y, x]))
                    for x, y in pts)
        return kps, grey

    def compute(self, image: Any, keypoints: Sequence[cv2.KeyPoint], descriptors: Any = None):
        grey = to_grey_float(image)
        kps = tuple(keypoints)
        if not kps:
            return kps, None
        pts = cv2.KeyPoint_convert(list(kps)).reshape(-1, 2).astype(np.float32) if kps else np.zeros((0, 2), np.float32)
        return kps, np.ascontiguousarray(self._describe(grey, pts), dtype=np.float32)

    def detectAndCompute(self, image: Any, mask: Any, descriptors: Any = None,
                         useProvidedKeypoints: bool = False, score_weight: Optional[np.ndarray] = None):
        if useProvidedKeypoints:
            raise ValueError(f"{self.name}: use compute(image, keypoints) for provided keypoints")
        kps, grey = self._detect(image, mask, score_weight)
        if not kps:
            return (), None
        pts = cv2.KeyPoint_convert(list(kps)).reshape(-1, 2).astype(np.float32) if kps else np.zeros((0, 2), np.float32)
        return kps, np.ascontiguousarray(self._describe(grey, pts), dtype=np.float32)

    def __deepcopy__(self, memo: dict) -> "LearnedFeature2D":
        """An independent adapter: own parameters and own dense-map cache; the network is
        shared (read-only at inference; it holds native sessions and locks that cannot be
        copied)."""
        twin = copy.copy(self)
        twin._cache_box = [self._cache]
        memo[id(self)] = twin
        return twin

    def getMaxFeatures(self) -> int:
        """The keypoint budget (``max_keypoints``): the over-detection lever of :func:`pixer_cv.wrap`."""
        return self.max_keypoints

    def setMaxFeatures(self, max_features: int) -> None:
        """Set the keypoint budget (a positive int)."""
        if isinstance(max_features, bool) or int(max_features) != max_features or max_features <= 0:
            raise ValueError(f"max_features must be a positive integer, got {max_features!r}")
        self.max_keypoints = int(max_features)

    def descriptorSize(self) -> int:
        return self.descriptor_dim

    def descriptorType(self) -> int:
        return cv2.CV_32F

    def defaultNorm(self) -> int:
        return cv2.NORM_L2

    def getDefaultName(self) -> str:
        return f"pixer_cv.{self.name}"

    def empty(self) -> bool:
        return False


def bilinear_sample(dense: np.ndarray, points: np.ndarray, stride: float, offset: float) -> np.ndarray:
    """Sample a (D, h, w) map at image points (N, 2) (x, y); cell i centre at stride·i + offset.
    Returns (N, D) float32 (L2-normalised)."""
    d, h, w = dense.shape
    gx = (points[:, 0] - offset) / stride
    gy = (points[:, 1] - offset) / stride
    mapx = np.clip(gx, 0, w - 1).astype(np.float32).reshape(1, -1)
    mapy = np.clip(gy, 0, h - 1).astype(np.float32).reshape(1, -1)
    out = np.stack([cv2.remap(dense[c], mapx, mapy, cv2.INTER_LINEAR)[0] for c in range(d)], axis=1)
    out /= np.linalg.norm(out, axis=1, keepdims=True).clip(1e-12)
    return out.astype(np.float32)


def load_state(module: Any, path: str, what: str, key: Optional[str] = None) -> None:
    """Load a state dict file (``weights_only``) into ``module``; clear errors naming the file."""
    from pixer_cv.runtime.weights import safe_torch_load

    state = safe_torch_load(path, what)
    if key is not None and isinstance(state, dict) and key in state:
        state = state[key]
    try:
        module.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise ValueError(f"{path} is not a {what} state dict: {str(exc).splitlines()[0]}") from None
