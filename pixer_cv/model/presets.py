"""Named network configurations.

``lite``       CPU default: stride-2 stem, features at stride 4 (stride-8 context fused back),
               1×1 heads; P/U are upsampled to image size by the runtime.
``silk-vgg4``  paper-faithful SiLK VGG-4: 4 blocks × 2 conv3×3 (64, 64, 128, 128), BN+ReLU,
               no pooling, valid padding (output (H−18)×(W−18), re-padded to image size),
               heads 128→128→1 and 128→128, descriptor dim 128.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..registry import Registry


@dataclass(frozen=True)
class PresetConfig:
    """Architecture hyper-parameters (frozen: typos raise instead of being ignored).

    Attributes:
        name: preset name.
        family: "lite" or "vgg" (which builder is used).
        channels: backbone widths.
        descriptor_dim: descriptor head output channels (training only).
        head_channels: hidden width of the keypoint / descriptor heads.
        uncertainty_channels: hidden width of the uncertainty head.
        stride: output stride w.r.t. the input image (1 = full resolution).
        border: pixels lost on each side by valid convolutions (re-padded by the runtime).
        pad_multiple: the runtime pads inputs so H and W are multiples of this.
    """

    name: str
    family: str
    channels: Tuple[int, ...]
    descriptor_dim: int
    head_channels: int
    uncertainty_channels: int
    stride: int
    border: int
    pad_multiple: int = 1


PRESETS: Registry[PresetConfig] = Registry("preset")
PRESETS.register(
    "lite",
    PresetConfig(
        name="lite", family="lite", channels=(8, 24, 48, 48), descriptor_dim=64,
        head_channels=32, uncertainty_channels=16, stride=4, border=0, pad_multiple=8,
    ),
)
PRESETS.register(
    "silk-vgg4",
    PresetConfig(
        name="silk-vgg4", family="vgg", channels=(64, 64, 128, 128), descriptor_dim=128,
        head_channels=128, uncertainty_channels=64, stride=1, border=9,
    ),
)
