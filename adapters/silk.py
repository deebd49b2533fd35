"""pixer_cv's own stage-1 network used as a SiLK-style detector + descriptor."""
from __future__ import annotations

from typing import Optional

import numpy as np
import torch

from pixer_cv.runtime.pixer import Pixer

from .base import LearnedFeature2D


class SilkDetector(LearnedFeature2D):
    """Keypoints = NMS/top-k of P at image resolution; descriptors = the descriptor head,
    bilinearly sampled at the keypoints (float32, L2-normalised, D = preset's descriptor_dim).

    Args:
        pixer: a Pixer (default: the shipped pretrained weights).
        Other keyword arguments: see :class:`LearnedFeature2D`.
    """

    name = "SILK"

    def __init__(self, pixer: Optional[Pixer] = None, **kwargs) -> None:
        super().__init__(**kwargs)
        self.pixer = pixer if pixer is not None else Pixer.from_pretrained()
        cfg = self.pixer.config
        self.descriptor_dim = cfg.descriptor_dim
        self.descriptor_grid = (float(cfg.stride), cfg.border + (cfg.stride - 1) / 2.0)

    def _compute_dense(self, grey: np.ndarray):
        net = self.pixer.net
        padded = self.pixer.pad_to_network(grey)
        with torch.inference_mode():
            out = net(torch.from_numpy(padded)[None, None])
            desc = net.descriptors(out.features)[0].numpy()
            prob = torch.sigmoid(out.logits)[0, 0].numpy()
        return self.pixer.to_image_size(prob, padded.shape, grey.shape), desc


