"""Random homographic pairs (SiLK-style) with their ground-truth homography.

Coordinate convention: pixel coordinates (x, y) with pixel centres at integers (OpenCV).
A *virtual crop* is the square [-1, 1]² in normalised coordinates; it is placed in the source
image (centre c, half-size r) and rendered to an S×S view: view pixel p ↦ normalised
q = (p − (S−1)/2) / ((S−1)/2). View 1 is the axis-aligned crop; view 2 samples the source at
H(q), where H = perspective ∘ rotation ∘ scale. ``PairSample.H_12`` maps view-1 pixel
coordinates to view-2 pixel coordinates (homogeneous, 3×3 float64):  p2 ~ H_12 · p1.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .augment import PhotometricConfig, photometric


@dataclass(frozen=True)
class HomographyConfig:
    """Ranges of the random homography on the virtual crop (SiLK's defaults)."""

    scale: tuple = (0.6, 0.9)
    rotation: float = 0.39        # in-plane, U(-r, r) rad
    perspective: float = 0.78     # out-of-plane tilt about x and y, U(-a, a) rad
    focal: float = 3.0            # virtual camera distance (normalised units)


@dataclass
class PairSample:
    """A homographic pair. view1/view2: float32 S×S in [0, 1]; H_12: 3×3 float64 (see module);
    valid1/valid2: bool S×S, True where the view shows real image content (not border fill)."""

    view1: np.ndarray
    view2: np.ndarray
    H_12: np.ndarray
    valid1: np.ndarray
    valid2: np.ndarray


def random_homography(rng: np.random.Generator, cfg: HomographyConfig = HomographyConfig()) -> np.ndarray:
    """3×3 homography on normalised coordinates: view-2 q ↦ source q (virtual crop [-1, 1]²)."""
    s = rng.uniform(*cfg.scale)
    a = rng.uniform(-cfg.rotation, cfg.rotation)
    S = np.diag([s, s, 1.0])
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    tx, ty = rng.uniform(-cfg.perspective, cfg.perspective, 2)
    # Plane z = 0 tilted by Rx(tx)·Ry(ty), placed at depth f, seen by a camera of focal f.
    rx = np.array([[1, 0, 0], [0, np.cos(tx), -np.sin(tx)], [0, np.sin(tx), np.cos(tx)]])
    ry = np.array([[np.cos(ty), 0, np.sin(ty)], [0, 1, 0], [-np.sin(ty), 0, np.cos(ty)]])
    rot = rx @ ry
    f = cfg.focal
    # (x, y) ↦ f·(rot·[x, y, 0] + [0, 0, f]) projected: columns r1, r2 and t = [0, 0, f].
    P = np.diag([f, f, 1.0]) @ np.column_stack([rot[:, 0], rot[:, 1], [0, 0, f]])
    P = P / P[2, 2]
    H = P @ R @ S
    # Re-centre so that the crop centre maps to the source centre (no translation drift).
    c = H @ np.array([0, 0, 1.0])
    c = c[:2] / c[2]
    T = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1.0]])
    return T @ H


def _view_to_norm(size: int) -> np.ndarray:
    h = (size - 1) / 2.0
    return np.array([[1 / h, 0, -1], [0, 1 / h, -1], [0, 0, 1.0]])


def sample_pair(image: np.ndarray, size: int, rng: np.random.Generator,
                hcfg: HomographyConfig = HomographyConfig(),
                pcfg: PhotometricConfig | None = PhotometricConfig()) -> PairSample:
    """Sample a homographic pair of S×S views from a grey uint8 or float image.

    The virtual crop is as large as fits (with margin for the warp) at a random position.
    """
    img = image.astype(np.float32) / 255.0 if image.dtype == np.uint8 else image.astype(np.float32)
    h, w = img.shape[:2]
    if min(h, w) < size:
        raise ValueError(f"image {w}×{h} is smaller than the crop size {size}")
    r = rng.uniform(0.5, 1.0) * (min(h, w) - 1) / 2.0 / 1.05
    r = max(r, (size - 1) / 2.0 * 0.9)
    cx = rng.uniform(r, w - 1 - r) if w - 1 > 2 * r else (w - 1) / 2
    cy = rng.uniform(r, h - 1 - r) if h - 1 > 2 * r else (h - 1) / 2
    A_src = np.array([[r, 0, cx], [0, r, cy], [0, 0, 1.0]])  # normalised → source pixels
    N = _view_to_norm(size)
    M1 = A_src @ N                                         # view-1 pixel → source pixel
    M2 = A_src @ random_homography(rng, hcfg) @ N          # view-2 pixel → source pixel
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    v1 = cv2.warpPerspective(img, M1, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT)
    v2 = cv2.warpPerspective(img, M2, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT)
    ones = np.ones((h, w), np.uint8)
    valid1 = cv2.warpPerspective(ones, M1, (size, size), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP) > 0
    valid2 = cv2.warpPerspective(ones, M2, (size, size), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP) > 0
    if pcfg is not None:
        v1, v2 = photometric(v1, rng, pcfg), photometric(v2, rng, pcfg)
    H_12 = np.linalg.inv(M2) @ M1
    return PairSample(view1=v1, view2=v2, H_12=H_12 / H_12[2, 2], valid1=valid1, valid2=valid2)


def warp_points(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a 3×3 homography to (N, 2) points → (N, 2) float64."""
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    ph = np.column_stack([pts, np.ones(len(pts))]) @ H.T
    return ph[:, :2] / ph[:, 2:3]
