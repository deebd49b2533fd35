"""Featureness for a folder of images: batched inference fed by a (torch) DataLoader.

Decoding runs in ``num_workers`` DataLoader processes while the main process runs the network
on batches (same-size images form one batch, see :meth:`Pixer.maps_batch`). Without torch, or
with ``num_workers=0``, a plain loop does the same in one process. To spread a large folder over
machines, give each one a ``shard=(i, n)``: it takes every n-th file starting at i (sorted
order), so n machines together cover the folder exactly once.

    pixer = Pixer.from_pretrained()
    for path, feat in iter_featureness(pixer, "frames/", batch_size=8, num_workers=2):
        ...   # feat.prob / feat.uncertainty / feat.mask, each H×W
"""
from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any, Callable, Iterator, List, Optional, Tuple, Union

import cv2
import numpy as np

from ..data.images import IMAGE_SUFFIXES  # noqa: E402  (one definition)


class ImageFiles:
    """Map-style dataset of the images in a folder: item i → (path str, H×W[×C] ndarray).

    Args:
        folder: directory to list.
        recursive: include sub-folders.
        shard: ``(i, n)``: keep files i, i+n, i+2n, … of the sorted list.

    Raises:
        FileNotFoundError / NotADirectoryError: no such folder; ValueError: no images in it,
        bad shard; on access, ValueError naming a file OpenCV cannot decode.
    """

    def __init__(self, folder: Union[str, Path], *, recursive: bool = False,
                 shard: Tuple[int, int] = (0, 1)) -> None:
        root = Path(folder)
        if not root.exists():
            raise FileNotFoundError(f"image folder not found: {root}")
        if not root.is_dir():
            raise NotADirectoryError(f"not a folder: {root}")
        index, count = (int(shard[0]), int(shard[1]))
        if count < 1 or not 0 <= index < count:
            raise ValueError(f"shard must be (i, n) with 0 <= i < n, got {shard}")
        pattern = "**/*" if recursive else "*"
        files = sorted(p for p in root.glob(pattern) if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ValueError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {root}")
        self.root = root
        self.files: List[Path] = files[index::count]

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int) -> Tuple[str, np.ndarray]:
        path = self.files[i]
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None or image.size == 0:
            raise ValueError(f"could not decode image {path}")
        return str(path), image


def _collate(items: List[Tuple[str, np.ndarray]]) -> List[Tuple[str, np.ndarray]]:
    return items  # images may differ in size: keep a list, the Pixer groups them


def _batches(dataset: ImageFiles, batch_size: int, num_workers: int) -> Iterator[List[Tuple[str, np.ndarray]]]:
    if num_workers > 0:
        if importlib.util.find_spec("torch") is None:
            raise ImportError("num_workers > 0 uses torch's DataLoader; install torch or use num_workers=0")
        from torch.utils.data import DataLoader

        loader = DataLoader(dataset, batch_size=batch_size, num_workers=num_workers,
                            collate_fn=_collate, shuffle=False)
        yield from loader
        return
    for start in range(0, len(dataset), batch_size):
        yield [dataset[i] for i in range(start, min(start + batch_size, len(dataset)))]


def iter_featureness(pixer: Any, folder: Union[str, Path], *, batch_size: int = 8, num_workers: int = 0,
                     recursive: bool = False, shard: Tuple[int, int] = (0, 1),
                     normalize: str = "none",
                     skip: Optional[Callable[[Path], bool]] = None) -> Iterator[Tuple[str, Any]]:
    """Yield ``(path, Featureness)`` for every image of ``folder`` in sorted order.

    Args:
        pixer: a :class:`~pixer_cv.Pixer`.
        folder: image folder (see :class:`ImageFiles` for ``recursive`` and ``shard``).
        batch_size: images per network call.
        num_workers: DataLoader decoding processes (0 = decode in this process).
        normalize: as :meth:`Pixer.featureness_batch` (maps only: apply a policy with
            :func:`pixer_cv.policies.apply_policy`).
        skip: leave out the files (paths) for which it is true, e.g. those already done.
    """
    if isinstance(batch_size, bool) or int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if int(num_workers) < 0:
        raise ValueError(f"num_workers must be >= 0, got {num_workers}")
    dataset = ImageFiles(folder, recursive=recursive, shard=shard)
    if skip is not None:
        dataset.files = [f for f in dataset.files if not skip(f)]
        if not dataset.files:
            return
    for batch in _batches(dataset, int(batch_size), int(num_workers)):
        paths = [p for p, _ in batch]
        feats = pixer.featureness_batch([img for _, img in batch], normalize=normalize)
        yield from zip(paths, feats)
