"""Hyper-parameters of a training stage (torch-free, so the CLI can read its defaults)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of one stage (saved beside every checkpoint)."""

    stage: str
    data: str
    out: str
    preset: str = "lite"
    steps: int = 1000
    batch_size: int = 8
    crop: int = 128
    lr: float = 1e-4
    rho_lr: float = 1e-2          # stage 2: lr of the variational log-σ parameters
    seed: int = 0
    ckpt_every: int = 100
    max_minutes: Optional[float] = None
    kl_weight: float = 1.0
    prior_scale: float = 0.1
    init_scale: float = 0.01
    mc_samples: int = 20
    v_ref_quantile: float = 0.99
    u_target: str = "variance"     # stage 3: what U imitates (pixer_cv.training.stages.U_TARGETS)
    u_at_median: Optional[float] = None  # stage 3: if set, v_ref makes U = this at the median
    #                                      training cell (instead of the v_ref_quantile rule)
    u_median_over: str = "all"     # cells for that median: "all", or "featureful" (P in its top
    #                                quartile on the crop set: where keypoints are)
    max_images: Optional[int] = None
    device: str = "cpu"            # "cpu", "cuda", "cuda:N" or "auto" (see resolve_device)
    init: Optional[str] = None     # stage 1: start from an inference weight file (fine-tuning)
    extra: Dict[str, float] = field(default_factory=dict)
