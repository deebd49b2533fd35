"""Inference backends: run the network on a (B, 1, H, W) float32 batch → (P, U) numpy maps."""
from __future__ import annotations

import copy
from typing import Callable, Tuple

import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from ..model import PixerNet
from ..registry import Registry

BACKENDS: Registry[Callable[..., "TorchBackend"]] = Registry("backend")


def fold_batchnorm(model: nn.Module) -> nn.Module:
    """Copy of ``model`` (eval mode) with every Conv2d→BatchNorm2d pair folded into one conv."""
    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            children = list(module.children())
            for i in range(len(children) - 1):
                conv, bn = children[i], children[i + 1]
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    module[i] = fuse_conv_bn_eval(conv, bn)
                    module[i + 1] = nn.Identity()
    return model


@BACKENDS.register("torch")
class TorchBackend:
    """PyTorch eager inference (``inference_mode``, BatchNorm folded)."""

    def __init__(self, model: PixerNet, device: str = "cpu") -> None:
        self.device = torch.device(device)
        self.model = fold_batchnorm(model).to(self.device)

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """batch: (B, 1, H, W) float32 → P, U: (B, h, w) float32 in [0, 1]."""
        with torch.inference_mode():
            x = torch.from_numpy(batch).to(self.device)
            prob, unc = self.model.predict(x)
        return prob[:, 0].float().cpu().numpy(), unc[:, 0].float().cpu().numpy()
