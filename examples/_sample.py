"""Plain-file access to a sequence folder for the examples (images/, calib.txt, poses.txt)."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Tuple

import cv2
import numpy as np


def sequence(path: Optional[str] = None) -> Tuple[List[Path], np.ndarray, np.ndarray]:
    """(image paths, K (3, 3), camera-to-world poses (N, 4, 4)) of ``path`` (default: the
    35-frame KITTI 00 sample bundled with pixer_cv)."""
    if path is None or path == "sample":
        from pixer_cv.data.sequences import sample_path

        path = str(sample_path())
    root = Path(path)
    images = sorted(p for p in (root / "images").iterdir() if p.suffix.lower() in (".png", ".jpg"))
    fx, fy, cx, cy = np.loadtxt(root / "calib.txt")[:4]
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], np.float64)
    poses = np.tile(np.eye(4), (len(images), 1, 1))
    poses[:, :3, :] = np.loadtxt(root / "poses.txt").reshape(-1, 3, 4)[: len(images)]
    return images, K, poses


def grey(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise FileNotFoundError(f"cannot read {path}")
    return img
