"""SuperPoint (DeTone et al., CVPRW 2018) — network re-implemented from the paper; weights are
NOT shipped (Magic Leap's are non-commercial): pass ``weights=`` a state-dict file whose keys
follow the original layer names (conv1a … convDb), e.g. the authors' ``superpoint_v1.pth``.
Loaded with ``weights_only=True``.
"""
from __future__ import annotations

from typing import Any, Optional

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


from .base import LearnedFeature2D, load_state


class SuperPointNet(nn.Module):
    """Shared VGG-style encoder (1/8 resolution), 65-channel detector head, 256-D descriptors."""

    def __init__(self) -> None:
        super().__init__()
        c1, c2, c3, c4, c5, d1 = 64, 64, 128, 128, 256, 256
        conv = lambda i, o, k=3: nn.Conv2d(i, o, k, padding=k // 2)  # noqa: E731
        self.conv1a, self.conv1b = conv(1, c1), conv(c1, c1)
        self.conv2a, self.conv2b = conv(c1, c2), conv(c2, c2)
        self.conv3a, self.conv3b = conv(c2, c3), conv(c3, c3)
        self.conv4a, self.conv4b = conv(c3, c4), conv(c4, c4)
        self.convPa, self.convPb = conv(c4, c5), conv(c5, 65, 1)
        self.convDa, self.convDb = conv(c4, c5), conv(c5, d1, 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (B, 1, H, W), H and W multiples of 8 → (heatmap (B, H, W), descriptors (B, 256, H/8, W/8))."""
        r = F.relu
        x = F.max_pool2d(r(self.conv1b(r(self.conv1a(x)))), 2)
        x = F.max_pool2d(r(self.conv2b(r(self.conv2a(x)))), 2)
        x = F.max_pool2d(r(self.conv3b(r(self.conv3a(x)))), 2)
        x = r(self.conv4b(r(self.conv4a(x))))
        semi = self.convPb(r(self.convPa(x)))
        desc = F.normalize(self.convDb(r(self.convDa(x))), dim=1)
        prob = F.softmax(semi, dim=1)[:, :64]              # drop the "no keypoint" dustbin
        b, _, h, w = prob.shape
        heat = prob.permute(0, 2, 3, 1).reshape(b, h, w, 8, 8).permute(0, 1, 3, 2, 4).reshape(b, h * 8, w * 8)
        return heat, desc


class SuperPointDetector(LearnedFeature2D):
    """SuperPoint keypoints (NMS on the heatmap) + 256-D float descriptors."""

    name = "SUPERPOINT"
    descriptor_dim = 256
    descriptor_grid = (8.0, 3.5)

    def __init__(self, weights: Optional[str] = None, *, max_keypoints: int = 2000, nms_radius: int = 4,
                 border: int = 4, threshold: float = 0.015, allow_random: bool = False, **kwargs: Any) -> None:
        super().__init__(max_keypoints=max_keypoints, nms_radius=nms_radius, border=border,
                         threshold=threshold, **kwargs)
        self.net = SuperPointNet().eval()
        if weights is None:
            if not allow_random:
                raise ValueError(
                    "SUPERPOINT needs weights=<path to a SuperPoint state dict> (not redistributable: "
                    "Magic Leap's weights are non-commercial); allow_random=True is for tests only"
                )
        else:
            load_state(self.net, weights, "SuperPoint (conv1a … convDb)")

    def _compute_dense(self, grey: np.ndarray):
        h, w = grey.shape
        H8, W8 = -(-h // 8) * 8, -(-w // 8) * 8
        x = np.pad(grey, ((0, H8 - h), (0, W8 - w)), mode="edge")
        with torch.inference_mode():
            heat, desc = self.net(torch.from_numpy(x)[None, None])
        return heat[0, :h, :w].numpy(), desc[0].numpy()


