"""Photometric augmentation of grey float images in [0, 1] (SiLK-style, each with probability p)."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class PhotometricConfig:
    """Probabilities and ranges of each augmentation."""

    p_brightness_contrast: float = 0.5
    brightness: float = 0.2        # additive, U(-b, b)
    contrast: tuple = (0.7, 1.3)   # multiplicative around the mean
    p_gamma: float = 0.3
    gamma: tuple = (0.7, 1.5)
    p_blur: float = 0.2
    blur_sigma: tuple = (0.3, 1.5)
    p_motion_blur: float = 0.1
    motion_kernel: tuple = (3, 9)
    p_noise: float = 0.3
    noise_sigma: tuple = (0.005, 0.03)


def photometric(img: np.ndarray, rng: np.random.Generator,
                cfg: PhotometricConfig = PhotometricConfig()) -> np.ndarray:
    """Augment a float32 H×W image in [0, 1]; returns a new float32 array in [0, 1]."""
    out = img.astype(np.float32, copy=True)
    if rng.random() < cfg.p_brightness_contrast:
        c = rng.uniform(*cfg.contrast)
        out = (out - out.mean()) * c + out.mean() + rng.uniform(-cfg.brightness, cfg.brightness)
        out = np.clip(out, 0, 1)
    if rng.random() < cfg.p_gamma:
        out = np.power(np.clip(out, 0, 1), rng.uniform(*cfg.gamma)).astype(np.float32)
    if rng.random() < cfg.p_blur:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(*cfg.blur_sigma))
    if rng.random() < cfg.p_motion_blur:
        k = int(rng.integers(cfg.motion_kernel[0], cfg.motion_kernel[1] + 1)) | 1
        kernel = np.zeros((k, k), np.float32)
        kernel[k // 2, :] = 1.0 / k
        rot = cv2.getRotationMatrix2D(((k - 1) / 2, (k - 1) / 2), rng.uniform(0, 180), 1.0)
        kernel = cv2.warpAffine(kernel, rot, (k, k))
        kernel /= max(kernel.sum(), 1e-6)
        out = cv2.filter2D(out, -1, kernel)
    if rng.random() < cfg.p_noise:
        out = out + rng.normal(0, rng.uniform(*cfg.noise_sigma), out.shape).astype(np.float32)
    return np.clip(out, 0, 1).astype(np.float32)
