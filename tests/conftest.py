"""Shared fixtures: real images (scikit-image's bundled data, ../shared when present) and Pixers."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from pixer_cv.runtime.pixer import Pixer

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"

# Tests share 2 cores with whatever else runs; one torch thread avoids oversubscription.
torch.set_num_threads(int(os.environ.get("PIXER_TEST_THREADS", "1")))


@pytest.fixture(scope="session")
def camera() -> np.ndarray:
    from skimage import data

    return np.ascontiguousarray(data.camera())  # 512×512 uint8 grey, real photo


@pytest.fixture(scope="session")
def astronaut_bgr() -> np.ndarray:
    from skimage import data

    return cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2BGR)  # 512×512×3 uint8


@pytest.fixture(scope="session")
def kitti_frame() -> np.ndarray:
    path = SHARED / "kitti_00_first200" / "images" / "000000.png"
    if path.exists():
        return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    from pixer_cv.data.sequences import sample_path  # bundled sample (same source)

    return cv2.imread(str(sorted((sample_path() / "images").iterdir())[0]), cv2.IMREAD_GRAYSCALE)


@pytest.fixture(scope="session")
def random_pixer() -> Pixer:
    torch.manual_seed(0)
    return Pixer(preset="lite", backend="torch")  # the reference the other backends are checked against


class RampPixer(Pixer):
    """Test double with known maps: P = x / (W − 1) (left→right ramp), U = y / (H − 1), given
    at full resolution through the public map source (:meth:`Pixer.coarse_maps_batch`)."""

    def coarse_maps_batch(self, images):
        from pixer_cv.runtime.pixer import CoarseMaps

        out = []
        for img in images:
            h, w = img.shape[:2]
            xs = np.linspace(0, 1, w, dtype=np.float32)[None].repeat(h, 0)
            ys = np.linspace(0, 1, h, dtype=np.float32)[:, None].repeat(w, 1)
            out.append(CoarseMaps(xs, ys, (h, w), (h, w), lambda m: m, True))
        return out


@pytest.fixture(scope="session")
def ramp_pixer() -> Pixer:
    return RampPixer(preset="lite", backend="torch")
