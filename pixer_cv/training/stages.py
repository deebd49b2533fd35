"""The three training stages as modules whose ``forward(batch)`` returns (loss, logs).

Hand-off: stage 1 → ``stage1/final.pt`` (deterministic SiLK net) → stage 2 converts it to a
Bayesian net → ``stage2/final.pt`` → stage 3 trains the uncertainty head of the stage-1 net
against the Monte-Carlo variance of the stage-2 net.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..model.bayesian import kl_divergence, set_stochastic
from ..model.network import PixerNet
from .losses import Correspondences, silk_loss


@dataclass
class Batch:
    """x1, x2: (B, 1, S, S) float32 views; corr: per-pair correspondences (may be empty)."""

    x1: torch.Tensor
    x2: torch.Tensor
    corr: List[Correspondences]

    def to(self, device: torch.device) -> "Batch":
        """This batch with every tensor (views and correspondence indices) on ``device``."""
        return Batch(self.x1.to(device), self.x2.to(device),
                     [Correspondences(c.idx1.to(device), c.idx2.to(device)) for c in self.corr])


def output_grid(net: PixerNet, size: int) -> Tuple[Tuple[int, int], int, float]:
    """((h, w), stride, offset) of the keypoint map for an S×S input; cell i centre = stride·i + offset."""
    cfg = net.config
    n = size // cfg.stride - 2 * cfg.border
    return (n, n), cfg.stride, cfg.border + (cfg.stride - 1) / 2.0


def _silk_terms(net: nn.Module, batch: Batch) -> Tuple[torch.Tensor, Dict[str, float]]:
    o1, o2 = net(batch.x1), net(batch.x2)
    d1, d2 = net.descriptors(o1.features), net.descriptors(o2.features)
    desc, kp, acc = [], [], []
    for b, corr in enumerate(batch.corr):
        t = silk_loss(d1[b], d2[b], o1.logits[b], o2.logits[b], corr)
        desc.append(t.descriptor)
        kp.append(t.keypoint)
        acc.append(t.matched_fraction)
    ld, lk = torch.stack(desc).mean(), torch.stack(kp).mean()
    return ld + lk, {"desc": ld.item(), "kp": lk.item(), "match": float(np.mean(acc))}


class Stage1(nn.Module):
    """SiLK: descriptor InfoNCE + keypoint BCE (uncertainty head frozen)."""

    def __init__(self, net: PixerNet) -> None:
        super().__init__()
        self.net = net
        self.net.uncertainty_head.requires_grad_(False)

    def forward(self, batch: Batch) -> Tuple[torch.Tensor, Dict[str, float]]:
        loss, logs = _silk_terms(self.net, batch)
        return loss, {"loss": loss.item(), **logs}


class Stage2(nn.Module):
    """Bayesian SiLK: SiLK loss + kl_weight · KL / n_data (n_data = training images)."""

    def __init__(self, bayes_net: PixerNet, n_data: int, kl_weight: float = 1.0) -> None:
        super().__init__()
        self.net = bayes_net
        self.net.uncertainty_head.requires_grad_(False)
        self.n_data, self.kl_weight = int(n_data), float(kl_weight)
        set_stochastic(self.net, True)

    def forward(self, batch: Batch) -> Tuple[torch.Tensor, Dict[str, float]]:
        silk, logs = _silk_terms(self.net, batch)
        kl = kl_divergence(self.net)
        loss = silk + self.kl_weight * kl / self.n_data
        return loss, {"loss": loss.item(), "silk": silk.item(), "kl": kl.item(), **logs}


@torch.no_grad()
def mc_variance(bayes_net: PixerNet, x: torch.Tensor, samples: int) -> torch.Tensor:
    """Per-cell variance of P over ``samples`` stochastic passes: (B, 1, h, w)."""
    return mc_raw(bayes_net, x, samples, "variance")


@torch.no_grad()
def mc_raw(bayes_net: PixerNet, x: torch.Tensor, samples: int, target: str = "variance",
           with_mean: bool = False):
    """The un-normalised Monte-Carlo quantity behind U (see :data:`U_TARGETS`): (B, 1, h, w);
    a target, so no gradient flows through it. ``with_mean``: also the MC mean of P."""
    if target not in U_TARGETS:
        raise ValueError(f"unknown U target {target!r}; choose from {sorted(U_TARGETS)}")
    bayes_net.eval()
    set_stochastic(bayes_net, True)
    logits = torch.stack([bayes_net(x).logits for _ in range(samples)])
    probs = torch.sigmoid(logits)
    mean = probs.mean(dim=0)
    if target == "logit-variance":
        raw = logits.var(dim=0, unbiased=True)
    else:
        raw = probs.var(dim=0, unbiased=True)
        if target == "relative-variance":
            raw = raw / (mean * (1 - mean)).clamp_min(1e-6)
    return (raw, mean) if with_mean else raw


U_TARGETS = {
    "variance": "U = clip(Var_MC[P] / v_ref, 0, 1), v_ref = the v_ref_quantile of Var_MC[P] on training crops",
    "relative-variance": "U = clip(Var_MC[P] / (m (1 - m)), 0, 1), m = Mean_MC[P] (the variance of a [0, 1] "
                         "variable with mean m is at most m (1 - m); no v_ref)",
    "logit-variance": "U = clip(Var_MC[logit P] / v_ref, 0, 1), v_ref = the v_ref_quantile of Var_MC[logit] "
                      "on training crops",
}
"""Definitions of the uncertainty target (``TrainConfig.u_target``): what the stage-3 head learns."""


class Stage3(nn.Module):
    """Uncertainty head: BCE against clip(MC variance / v_ref, 0, 1).

    The stage-1 net (deterministic, frozen, eval-mode BatchNorm) provides features and P;
    ``v_ref`` (a high quantile of the MC variance on training crops) maps variance to [0, 1].
    """

    def __init__(self, det_net: PixerNet, bayes_net: PixerNet, v_ref: float, samples: int = 20,
                 u_target: str = "variance") -> None:
        super().__init__()
        if samples < 2:
            raise ValueError("stage 3 needs at least 2 Monte-Carlo samples")
        if u_target not in U_TARGETS:
            raise ValueError(f"unknown U target {u_target!r}; choose from {sorted(U_TARGETS)}")
        self.net, self.bayes = det_net, bayes_net
        self.v_ref, self.samples, self.u_target = float(v_ref), int(samples), u_target
        self.net.requires_grad_(False)
        self.net.uncertainty_head.requires_grad_(True)
        self.bayes.requires_grad_(False)

    def train(self, mode: bool = True) -> "Stage3":
        super().train(mode)
        self.net.eval()      # frozen BN statistics
        self.bayes.eval()
        self.net.uncertainty_head.train(mode)
        return self

    def forward(self, batch: Batch) -> Tuple[torch.Tensor, Dict[str, float]]:
        x = batch.x1
        target = (mc_raw(self.bayes, x, self.samples, self.u_target) / self.v_ref).clamp(0, 1)
        with torch.no_grad():
            out = self.net(x)
            prob = torch.sigmoid(out.logits)
        logits = self.net.uncertainty_logits(out.features, prob)
        loss = F.binary_cross_entropy_with_logits(logits, target)
        return loss, {"loss": loss.item(), "target_mean": target.mean().item()}
