"""pixer_cv's own stage-1 network used as a SiLK-style detector + descriptor."""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np
import torch

from pixer_cv.features import DETECTORS
from pixer_cv.runtime.pixer import Pixer

from .base import LearnedFeature2D, bilinear_sample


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
        self.descriptor_dim = self.pixer.config.descriptor_dim
        self._cache: tuple = (None, None, None)

    def _dense(self, grey: np.ndarray):
        key = (grey.shape, hash(grey[::7, ::7].tobytes()))
        if self._cache[0] == key:
            return self._cache[1], self._cache[2]
        net, cfg = self.pixer.net, self.pixer.config
        padded = self.pixer._pad_to_network(grey)
        with torch.inference_mode():
            out = net(torch.from_numpy(padded)[None, None])
            desc = net.descriptors(out.features)[0].numpy()
            logits = out.logits[0, 0].numpy()
        prob = 1.0 / (1.0 + np.exp(-logits))
        score = self.pixer._to_image_size(prob.astype(np.float32), padded.shape, grey.shape)
        self._cache = (key, score, desc)
        return score, desc

    def _score_map(self, grey: np.ndarray) -> np.ndarray:
        return self._dense(grey)[0]

    def _describe(self, grey: np.ndarray, points: np.ndarray) -> np.ndarray:
        cfg = self.pixer.config
        desc = self._dense(grey)[1]
        return bilinear_sample(desc, points, cfg.stride, cfg.border + (cfg.stride - 1) / 2.0)


DETECTORS.register("SILK", lambda **kw: SilkDetector(**kw))
