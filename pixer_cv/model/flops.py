"""Analytic FLOP count of a network's convolutions (2 × multiply-accumulates)."""
from __future__ import annotations

import torch
from torch import nn


def count_conv_flops(model: nn.Module, height: int, width: int, *, uncertainty: bool = True) -> int:
    """FLOPs (2·MAC) of all Conv2d layers for one (1, 1, height, width) inference pass.

    BatchNorm, ReLU, bilinear upsampling and the sigmoid are not counted (< 2 % here).
    The descriptor head is not run at inference, so it is not counted.
    """
    total = 0

    def hook(mod: nn.Conv2d, _inp, out: torch.Tensor) -> None:
        nonlocal total
        k = mod.kernel_size[0] * mod.kernel_size[1]
        total += 2 * out.numel() * (mod.in_channels // mod.groups) * k

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    try:
        was_training = model.training
        model.eval()
        with torch.inference_mode():
            x = torch.zeros(1, 1, height, width)
            if uncertainty:
                model.predict(x)
            else:
                model(x)
        model.train(was_training)
    finally:
        for h in handles:
            h.remove()
    return total
