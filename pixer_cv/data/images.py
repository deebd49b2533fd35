"""Recursive image-folder data set (grey uint8 in memory) with a deterministic held-out split."""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import List, Optional, Union

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
"""Image file suffixes pixer_cv reads (everywhere: training folders, sequences, folder inference)."""


def list_images(root: Union[str, Path]) -> List[Path]:
    """All image files under ``root`` (recursive), sorted."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"image folder not found: {root}")
    files = sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not files:
        raise ValueError(f"no images ({', '.join(IMAGE_SUFFIXES)}) found under {root}")
    return files


def is_held_out(path: Path, fraction: float = 0.1) -> bool:
    """Deterministic split by file name hash (independent of folder order and machine)."""
    digest = hashlib.sha1(path.name.encode()).digest()
    return int.from_bytes(digest[:4], "little") / 2**32 < fraction


class ImageFolder:
    """Grey images of a folder, loaded once into memory.

    Args:
        root: folder searched recursively for jpg/png/….
        split: "train" (default, the ~90 % not held out), "val" (the held-out ~10 %) or "all".
        min_side: images whose short side is below this are upscaled to it (crops need room).
        max_images: keep only the first N (after the split), for quick runs.
    """

    def __init__(self, root: Union[str, Path], split: str = "train", *, min_side: int = 0,
                 max_images: Optional[int] = None) -> None:
        if split not in ("train", "val", "all"):
            raise ValueError(f"split must be 'train', 'val' or 'all', got {split!r}")
        files = list_images(root)
        if split != "all":
            files = [f for f in files if is_held_out(f) == (split == "val")]
        if max_images is not None:
            files = files[: int(max_images)]
        if not files:
            raise ValueError(f"split {split!r} of {root} is empty")
        self.root = Path(root)
        self.files = files
        self.images: List[np.ndarray] = []
        for f in files:
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise ValueError(f"could not decode image {f}")
            short = min(img.shape)
            if min_side and short < min_side:
                s = min_side / short
                img = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_LINEAR)
            self.images.append(img)

    def __len__(self) -> int:
        return len(self.images)

    def __getitem__(self, i: int) -> np.ndarray:
        return self.images[i]

    def summary(self) -> dict:
        """JSON-able description (saved beside checkpoints)."""
        h = hashlib.sha1("\n".join(f.name for f in self.files).encode()).hexdigest()
        return {"root": str(self.root.resolve()), "images": len(self.files), "names_sha1": h}
