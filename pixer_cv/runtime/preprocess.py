"""Image I/O contract of the runtime.

Input images: numpy arrays, H×W (grey), H×W×1, H×W×3 (BGR, OpenCV order) or H×W×4 (BGRA).
dtypes: uint8 (0–255), uint16 (0–65535), float32/float64 in [0, 1]. Colour is converted to grey
with OpenCV's BGR→grey weights. Any other dtype, NaN/inf, or out-of-range floats raise.
Output of :func:`to_grey_float`: C-contiguous float32 H×W in [0, 1].
"""
from __future__ import annotations

from typing import Optional, TYPE_CHECKING, Sequence

import cv2
import numpy as np

if TYPE_CHECKING:
    from ..model.presets import PresetConfig

_SCALE = {np.dtype(np.uint8): 1.0 / 255.0, np.dtype(np.uint16): 1.0 / 65535.0}


def check_image(image: object, name: str = "image") -> np.ndarray:
    """Validate shape and dtype; returns ``image`` as an ndarray (no copy)."""
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(image).__name__}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
        raise ValueError(
            f"{name} must have shape H×W, H×W×1, H×W×3 or H×W×4, got {image.shape}"
        )
    if image.dtype not in _SCALE and image.dtype.kind != "f":
        raise TypeError(
            f"{name} dtype must be uint8, uint16, float32 or float64, got {image.dtype}"
        )
    return image


def check_range(image: np.ndarray, name: str = "image") -> np.ndarray:
    """A float ``image`` must be finite and in [0, 1] (ValueError naming the fix); other dtypes
    pass unchanged. The one range check of every path (network or not, concurrent or not)."""
    if image.dtype.kind == "f" and image.size:
        if not np.isfinite(image).all():
            raise ValueError(f"{name} contains NaN or inf")
        lo, hi = float(image.min()), float(image.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(
                f"float {name} must be in [0, 1], got range [{lo:.4g}, {hi:.4g}] "
                "(divide by 255 for 8-bit data)"
            )
    return image


def to_grey_float(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Convert a validated image to float32 grey H×W in [0, 1] (see module docstring)."""
    image = check_image(image, name)
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {image.shape})")
    if image.dtype.kind == "f":
        grey = check_range(image, name).astype(np.float32, copy=False)
    else:
        grey = image.astype(np.float32) * np.float32(_SCALE[image.dtype])
    if grey.ndim == 3:
        if grey.shape[2] == 1:
            grey = grey[:, :, 0]
        else:
            code = cv2.COLOR_BGR2GRAY if grey.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
            grey = cv2.cvtColor(np.ascontiguousarray(grey), code)
    return np.ascontiguousarray(grey, dtype=np.float32)


def pixel_index(points: np.ndarray, shape: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre rule: point (x, y) belongs to pixel (row, col) = (floor(y+0.5), floor(x+0.5)),
    clipped to the image."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, shape[1] - 1).astype(np.intp)
    rows = np.clip(np.floor(pts[:, 1] + 0.5), 0, shape[0] - 1).astype(np.intp)
    return rows, cols


def pad_for_network(grey: np.ndarray, config: "PresetConfig") -> np.ndarray:
    """Replicate-pad a float32 H×W image on the bottom/right to the network's input multiple.

    Args:
        grey: (H, W) float32 in [0, 1].
        config: the network preset (its ``stride``, ``pad_multiple`` and ``border``).

    Returns:
        (H', W') float32 with H', W' multiples of ``max(stride, pad_multiple)`` and at least
        ``2·border + 8``.
    """
    s, b = max(config.stride, config.pad_multiple), config.border
    h, w = grey.shape
    min_side = 2 * b + 8
    ph = max(-(-h // s) * s, min_side) - h
    pw = max(-(-w // s) * s, min_side) - w
    if ph or pw:
        grey = cv2.copyMakeBorder(grey, 0, ph, 0, pw, cv2.BORDER_REPLICATE)
    return grey


def check_mask(mask: object, image: np.ndarray, name: str = "mask") -> Optional[np.ndarray]:
    """Validate a cv2-style mask for ``image``; returns uint8 H×W (non-zero keep) or None."""
    if mask is None:
        return None
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray or None, got {type(mask).__name__}")
    if mask.ndim == 3 and mask.shape[2] == 1:
        mask = mask[:, :, 0]
    if mask.ndim != 2:
        raise ValueError(f"{name} must be 2-D (H×W), got shape {mask.shape}")
    if mask.shape != image.shape[:2]:
        raise ValueError(f"{name} has shape {mask.shape} but the image is {image.shape[:2]} (H×W)")
    if mask.dtype == np.bool_:
        return mask.astype(np.uint8) * np.uint8(255)
    if mask.dtype != np.uint8:
        raise TypeError(f"{name} dtype must be uint8 (non-zero = keep) or bool, got {mask.dtype}")
    return np.ascontiguousarray(mask)
