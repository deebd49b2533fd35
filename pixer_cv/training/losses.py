"""SiLK losses, re-implemented from the paper's description (Gleize et al., ICCV 2023).

For a homographic pair, dense descriptors of both views live on the network's output grid
(stride s; cell i's centre is at pixel s·i + (s−1)/2). Ground-truth correspondences are the
*mutual* nearest cells under the homography. Then

* descriptor loss: symmetric InfoNCE over the cosine-similarity matrix / τ (τ = 0.1):
  −log softmax_row[i, j] − log softmax_col[i, j] averaged over correspondences (i, j);
* keypoint loss: BCE of the keypoint logit of cell i against "the round-trip nearest-neighbour
  match of i (in descriptor space) is its true correspondence", on cells that have one (both views).

Row / column log-sum-exps are computed in blocks of ``block`` rows so the memory of the
similarity matrix is bounded by block × N per step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ..data.homography import warp_points
from ..runtime.preprocess import pixel_index


@dataclass
class Correspondences:
    """Mutual ground-truth matches between the output grids of two views (flat cell indices)."""

    idx1: torch.Tensor  # (M,) int64
    idx2: torch.Tensor  # (M,) int64


def grid_centres(h: int, w: int, stride: int, offset: float) -> np.ndarray:
    """(h·w, 2) pixel (x, y) centres of output cells, row-major."""
    ys, xs = np.mgrid[0:h, 0:w]
    return np.column_stack([xs.ravel(), ys.ravel()]) * stride + offset


def _cell_validity(valid: np.ndarray | None, centres: np.ndarray) -> np.ndarray:
    if valid is None:
        return np.ones(len(centres), dtype=bool)
    r, c = pixel_index(centres, valid.shape)  # the package's pixel-centre rule
    return valid[r, c]


def mutual_correspondences(H_12: np.ndarray, hw: tuple, stride: int, offset: float,
                           valid1: np.ndarray | None = None,
                           valid2: np.ndarray | None = None) -> Correspondences:
    """Cells i ↔ j with nearest(H_12·c_i) = j and nearest(H_12⁻¹·c_j) = i, inside and valid.

    Args:
        H_12: 3×3 view-1 → view-2 pixel homography.
        hw: output grid size (h, w), the same for both views.
        stride, offset: cell i's centre is at pixel stride·i + offset.
        valid1, valid2: optional bool pixel masks of real content in each view.
    """
    h, w = hw
    c = grid_centres(h, w, stride, offset)
    ok1, ok2 = _cell_validity(valid1, c), _cell_validity(valid2, c)

    def nearest(points: np.ndarray, ok_target: np.ndarray) -> np.ndarray:
        g = np.floor((points - offset) / stride + 0.5).astype(np.int64)  # nearest cell, same rule
        inside = (g[:, 0] >= 0) & (g[:, 0] < w) & (g[:, 1] >= 0) & (g[:, 1] < h)
        idx = np.where(inside, g[:, 1] * w + g[:, 0], 0)
        return np.where(inside & ok_target[idx], idx, -1)

    n12 = nearest(warp_points(H_12, c), ok2)
    n21 = nearest(warp_points(np.linalg.inv(H_12), c), ok1)
    i = np.nonzero((n12 >= 0) & ok1)[0]
    j = n12[i]
    mutual = n21[j] == i
    return Correspondences(torch.from_numpy(i[mutual]), torch.from_numpy(j[mutual]))


def _blocked_logsumexp_rows(d1: torch.Tensor, d2: torch.Tensor, tau: float, block: int) -> torch.Tensor:
    return torch.cat([torch.logsumexp(d1[s:s + block] @ d2.T / tau, dim=1)
                      for s in range(0, d1.shape[0], block)])


def _blocked_argmax_rows(d1: torch.Tensor, d2: torch.Tensor, block: int) -> torch.Tensor:
    return torch.cat([(d1[s:s + block] @ d2.T).argmax(dim=1) for s in range(0, d1.shape[0], block)])


@dataclass
class SilkLossTerms:
    descriptor: torch.Tensor
    keypoint: torch.Tensor
    matched_fraction: float  # fraction of correspondences that survive the round trip

    @property
    def total(self) -> torch.Tensor:
        return self.descriptor + self.keypoint


def silk_loss(desc1: torch.Tensor, desc2: torch.Tensor, logit1: torch.Tensor, logit2: torch.Tensor,
              corr: Correspondences, *, tau: float = 0.1, block: int = 1024) -> SilkLossTerms:
    """SiLK loss of one pair.

    Args:
        desc1, desc2: (D, h, w) L2-normalised descriptors of the two views.
        logit1, logit2: (1, h, w) keypoint logits.
        corr: mutual ground-truth correspondences (flat indices into h·w).
    """
    d1 = desc1.flatten(1).T  # (N, D)
    d2 = desc2.flatten(1).T
    l1, l2 = logit1.flatten(), logit2.flatten()
    if corr.idx1.numel() == 0:
        zero = (d1.sum() + d2.sum() + l1.sum() + l2.sum()) * 0.0
        return SilkLossTerms(zero, zero, 0.0)
    i, j = corr.idx1, corr.idx2
    pos = (d1[i] * d2[j]).sum(dim=1) / tau
    lse_rows = _blocked_logsumexp_rows(d1[i], d2, tau, block)   # softmax over view-2 cells
    lse_cols = _blocked_logsumexp_rows(d2[j], d1, tau, block)   # softmax over view-1 cells
    descriptor = ((lse_rows - pos) + (lse_cols - pos)).mean() / 2
    with torch.no_grad():
        dd1, dd2 = d1.detach(), d2.detach()
        nn12 = _blocked_argmax_rows(dd1, dd2, block)   # (N1,)
        nn21 = _blocked_argmax_rows(dd2, dd1, block)   # (N2,)
        # Round trip i → nn12[i] → nn21[nn12[i]] succeeds and lands on the true match: for a
        # mutual correspondence (i, j) this is the same event seen from either view.
        target = ((nn12[i] == j) & (nn21[j] == i)).float()
    keypoint = (F.binary_cross_entropy_with_logits(l1[i], target)
                + F.binary_cross_entropy_with_logits(l2[j], target)) / 2
    return SilkLossTerms(descriptor, keypoint, float(target.mean()))
