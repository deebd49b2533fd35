"""Building blocks. Every learnable conv is a plain ``nn.Conv2d`` so that
:mod:`pixer_cv.model.bayesian` can swap it for a variational layer."""
from __future__ import annotations

from torch import nn


def conv_bn_relu(cin: int, cout: int, *, stride: int = 1, padding: int = 1) -> nn.Sequential:
    """conv3×3 (no bias) → BatchNorm → ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=padding, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def head(cin: int, hidden: int, cout: int, *, kernel: int = 1) -> nn.Sequential:
    """conv(k×k, valid) → ReLU → conv1×1: the SiLK head shape."""
    return nn.Sequential(
        nn.Conv2d(cin, hidden, kernel, padding=0),
        nn.ReLU(inplace=True),
        nn.Conv2d(hidden, cout, 1),
    )
