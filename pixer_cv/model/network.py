"""The PIXER network: backbone, keypoint head (P), descriptor head (training), uncertainty head (U)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn.functional as F
from torch import nn

from .layers import conv_bn_relu, head
from .presets import PresetConfig


@dataclass
class PixerOutput:
    """Dense network outputs at the network's output resolution (h, w).

    Attributes:
        logits: (B, 1, h, w) float32 keypoint logits; P = sigmoid(logits).
        features: (B, C, h, w) float32 backbone features (input of the heads).
    """

    logits: torch.Tensor
    features: torch.Tensor


class LiteBackbone(nn.Module):
    """Stride-2 stem → stride 4 → stride 8 context, fused back to stride 4 (a 2-level FPN)."""

    def __init__(self, channels: tuple[int, ...]) -> None:
        super().__init__()
        c1, c2, c3, c4 = channels
        self.stem = conv_bn_relu(1, c1, stride=2)
        self.down4 = conv_bn_relu(c1, c2, stride=2)
        self.down8 = conv_bn_relu(c2, c3, stride=2)
        self.body8 = conv_bn_relu(c3, c4)
        self.lateral = nn.Conv2d(c2, c4, 1)
        self.out_channels = c4

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f4 = self.down4(self.stem(x))
        f8 = self.body8(self.down8(f4))
        # Inputs are padded to a multiple of 8, so f4 is exactly twice f8 (a static-shape op,
        # friendly to ONNX/cv2.dnn export).
        up = F.interpolate(f8, scale_factor=2.0, mode="bilinear", align_corners=False)
        return F.relu(up + self.lateral(f4))


class VGGBackbone(nn.Module):
    """SiLK VGG-4: blocks of 2 × (conv3×3 valid, BN, ReLU), no pooling."""

    def __init__(self, channels: tuple[int, ...]) -> None:
        super().__init__()
        layers = []
        cin = 1
        for c in channels:
            layers += [conv_bn_relu(cin, c, padding=0), conv_bn_relu(c, c, padding=0)]
            cin = c
        self.layers = nn.Sequential(*layers)
        self.out_channels = cin

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


_BACKBONES = {"lite": LiteBackbone, "vgg": VGGBackbone}


class UtilityHead(nn.Module):
    """Keypoint utility (issue #27): the logit of "a keypoint here makes a geometrically
    correct match to a later frame", trained on :mod:`pixer_cv.data.utility_labels`.

    Inputs per output cell: the backbone features, P, a context of the features ±8 cells
    around (a dilated 3×3 conv on an 8-channel projection) and the cell's normalised image
    coordinates ((j + ½)/w, (i + ½)/h), so position is learnable and content can add to it.
    1×1 convolutions after that: cheap at the network's output resolution.

    Args:
        channels: backbone feature channels.
        hidden: hidden width.
        context_channels / dilation: the context branch.
    """

    def __init__(self, channels: int, hidden: int = 16, context_channels: int = 8,
                 dilation: int = 8, grid_rows: int = 0, grid_cols: int = 0) -> None:
        super().__init__()
        self.position = PositionGrid(grid_rows, grid_cols) if grid_rows > 0 and grid_cols > 0 else None
        self.project = nn.Conv2d(channels, context_channels, 1)
        self.context = nn.Conv2d(context_channels, context_channels, 3, padding=dilation,
                                 dilation=dilation)
        self.mlp = nn.Sequential(
            nn.Conv2d(channels + context_channels + 3, hidden, 1), nn.ReLU(inplace=True),
            nn.Conv2d(hidden, hidden, 1), nn.ReLU(inplace=True),
            nn.Conv2d(hidden, 1, 1),
        )

    def forward(self, features: torch.Tensor, prob: torch.Tensor) -> torch.Tensor:
        """features (B, C, h, w), P (B, 1, h, w) → utility logits (B, 1, h, w)."""
        ctx = F.relu(self.context(F.relu(self.project(features))))
        ones = torch.ones_like(prob)
        # normalised coordinates from cumulative sums (static-shape ops, exportable)
        xs = (torch.cumsum(ones, dim=3) - 0.5) / ones.sum(dim=3, keepdim=True)
        ys = (torch.cumsum(ones, dim=2) - 0.5) / ones.sum(dim=2, keepdim=True)
        logits = self.mlp(torch.cat([features, ctx, prob, xs, ys], dim=1))
        if self.position is not None:
            logits = logits + self.position(xs, ys)
        return logits


class PositionGrid(nn.Module):
    """A learnable (rows × cols) logit table over normalised image coordinates, read
    bilinearly (cell centres at ((c + ½)/cols, (r + ½)/rows), edge-clamped) and added to the
    utility logit (issue #28): position gets capacity of its own — a small MLP on raw x, y
    learns it worse than a table does (issue #27) — and a rig's calibration can fit it.

    The read is a sum of tent functions (Abs, ReLU, a 1×1 conv, a product, a sum): static
    ops that export to ONNX without a Resize. Zero-initialised: a fresh grid adds nothing.
    """

    def __init__(self, rows: int, cols: int) -> None:
        super().__init__()
        self.table = nn.Parameter(torch.zeros(int(rows), int(cols)))
        self.register_buffer("_col_centres", torch.arange(int(cols), dtype=torch.float32).view(1, -1, 1, 1),
                             persistent=False)
        self.register_buffer("_row_centres", torch.arange(int(rows), dtype=torch.float32).view(1, -1, 1, 1),
                             persistent=False)

    @staticmethod
    def _tents(coord: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
        n = centres.shape[1]
        u = torch.clamp(coord * n - 0.5, 0.0, float(n - 1))
        return F.relu(1.0 - torch.abs(u - centres))  # (B, n, h, w), sums to 1 per pixel

    def forward(self, xs: torch.Tensor, ys: torch.Tensor) -> torch.Tensor:
        """xs, ys (B, 1, h, w) normalised coordinates in (0, 1) → (B, 1, h, w) table logits."""
        tx = self._tents(xs, self._col_centres)
        ty = self._tents(ys, self._row_centres)
        along_x = F.conv2d(tx, self.table.view(self.table.shape[0], self.table.shape[1], 1, 1))
        return (along_x * ty).sum(dim=1, keepdim=True)


class PixerNet(nn.Module):
    """SiLK-style fully-convolutional network with a PIXER uncertainty head.

    Input: (B, 1, H, W) float32 grey image in [0, 1], H and W multiples of ``pad_multiple``
    (the runtime pads); for valid-padding presets the output shrinks by ``border`` per side.
    """

    def __init__(self, config: PresetConfig) -> None:
        super().__init__()
        if config.family not in _BACKBONES:
            raise ValueError(f"unknown network family {config.family!r}")
        self.config = config
        self.backbone = _BACKBONES[config.family](config.channels)
        c = self.backbone.out_channels
        k = 3 if config.family == "vgg" else 1  # vgg heads lose one more pixel per side
        self.keypoint_head = head(c, config.head_channels, 1, kernel=k)
        self.descriptor_head = head(c, config.head_channels, config.descriptor_dim, kernel=k)
        # Uncertainty head: backbone features + P → U logit. 1×1 keeps it cheap; for the
        # vgg preset the features are cropped to the heads' output size first.
        self.uncertainty_head = nn.Sequential(
            nn.Conv2d(c + 1, config.uncertainty_channels, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(config.uncertainty_channels, config.uncertainty_channels, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(config.uncertainty_channels, 1, 1),
        )
        self._head_crop = (k - 1) // 2
        self.utility_head: Optional[UtilityHead] = None  # added by add_utility_head()

    def add_utility_head(self, **kwargs: int) -> UtilityHead:
        """Attach a fresh :class:`UtilityHead` (weights with one load it automatically)."""
        self.utility_head = UtilityHead(self.backbone.out_channels, **kwargs)
        return self.utility_head

    def _crop(self, features: torch.Tensor) -> torch.Tensor:
        b = self._head_crop
        return features[..., b:-b, b:-b] if b else features

    def forward(self, image: torch.Tensor) -> PixerOutput:
        """Backbone + keypoint head. Returns logits (B,1,h,w) and features (B,C,h',w')."""
        features = self.backbone(image)
        return PixerOutput(logits=self.keypoint_head(features), features=features)

    def descriptors(self, features: torch.Tensor) -> torch.Tensor:
        """L2-normalised dense descriptors (B, D, h, w) (training / SiLK detector use)."""
        return F.normalize(self.descriptor_head(features), dim=1)

    def uncertainty_logits(self, features: torch.Tensor, prob: torch.Tensor) -> torch.Tensor:
        """U logits (B, 1, h, w) from features and P (B, 1, h, w); U = sigmoid(logits)."""
        return self.uncertainty_head(torch.cat([self._crop(features), prob], dim=1))

    def predict(self, image: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """(P, U), each (B, 1, h, w) float32 in [0, 1], at the network's output resolution;
        (P, U, utility) when the network has a utility head."""
        out = self.forward(image)
        prob = torch.sigmoid(out.logits)
        unc = torch.sigmoid(self.uncertainty_logits(out.features, prob))
        if self.utility_head is None:
            return prob, unc
        return prob, unc, torch.sigmoid(self.utility_head(self._crop(out.features), prob))

    def silk_parameters(self) -> int:
        """Parameter count of backbone + keypoint + descriptor heads (the SiLK part)."""
        mods = (self.backbone, self.keypoint_head, self.descriptor_head)
        return sum(p.numel() for m in mods for p in m.parameters())


def build_model(preset: str = "lite") -> PixerNet:
    """Instantiate a randomly initialised :class:`PixerNet` for ``preset``
    (:data:`pixer_cv.model.presets.PRESETS`)."""
    from .presets import PRESETS

    return PixerNet(PRESETS.get(preset))
