"""The position-prior control (issue #22, item 5): how likely a keypoint makes a correct match,
knowing only *where* it is in the image.

Fit on utility labels (:mod:`pixer_cv.data.utility_labels`, training sequences): the image is
cut into ``bins`` = (columns, rows) cells of normalised coordinates (x/W, y/H); a cell's prior
is its share of correct labels, smoothed towards ½ (``(positives + α) / (labelled + 2α)``). No
pixel is looked at. A learned featureness that does not beat this, at equal count from the same
candidates, has learned position, not content.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence, Tuple, Union

import numpy as np


@dataclass(frozen=True)
class PositionPrior:
    """Attributes:
        table: (rows, columns) float64 prior per cell, in [0, 1].
        alpha: the smoothing it was fitted with.
    """

    table: np.ndarray
    alpha: float = 1.0

    @property
    def bins(self) -> Tuple[int, int]:
        """(columns, rows)."""
        return int(self.table.shape[1]), int(self.table.shape[0])

    @classmethod
    def fit(cls, frames: Sequence[Any], bins: Tuple[int, int] = (16, 8), column: int = 0,
            alpha: float = 1.0) -> "PositionPrior":
        """Fit on :class:`~pixer_cv.data.utility_labels.FrameLabels` (their ``points``,
        ``shape`` and label ``column``; −1 labels are ignored)."""
        cols, rows = int(bins[0]), int(bins[1])
        if cols < 1 or rows < 1 or not float(alpha) >= 0:
            raise ValueError(f"bins must be ≥ 1 and alpha ≥ 0, got {bins}, {alpha}")
        pos = np.zeros((rows, cols))
        tot = np.zeros((rows, cols))
        for f in frames:
            lab = np.asarray(f.labels)[:, column]
            ok = lab >= 0
            if not ok.any():
                continue
            r, c = _cells(np.asarray(f.points)[ok], f.shape, (cols, rows))
            np.add.at(tot, (r, c), 1.0)
            np.add.at(pos, (r, c), (lab[ok] == 1).astype(np.float64))
        if tot.sum() == 0:
            raise ValueError("no labelled keypoints to fit a position prior on")
        return cls((pos + alpha) / np.maximum(tot + 2 * alpha, 1e-12), float(alpha))

    def score(self, points: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
        """(N,) float64 prior of (N, 2) (x, y) points in an image of ``shape`` (H, W)."""
        r, c = _cells(np.asarray(points, np.float64).reshape(-1, 2), shape, self.bins)
        return self.table[r, c]

    def save(self, path: Union[str, Path]) -> None:
        Path(path).write_text(json.dumps({"table": self.table.tolist(), "alpha": self.alpha}) + "\n")

    @classmethod
    def load(cls, path: Union[str, Path]) -> "PositionPrior":
        data = json.loads(Path(path).read_text())
        table = np.asarray(data["table"], np.float64)
        if table.ndim != 2 or not ((table >= 0) & (table <= 1)).all():
            raise ValueError(f"{path} is not a position prior (a 2-D table of values in [0, 1])")
        return cls(table, float(data.get("alpha", 1.0)))


def _cells(points: np.ndarray, shape: Tuple[int, int], bins: Tuple[int, int]) -> Tuple[np.ndarray, np.ndarray]:
    h, w = int(shape[0]), int(shape[1])
    cols, rows = bins
    c = np.clip((points[:, 0] / max(w, 1) * cols).astype(np.int64), 0, cols - 1)
    r = np.clip((points[:, 1] / max(h, 1) * rows).astype(np.int64), 0, rows - 1)
    return r, c
