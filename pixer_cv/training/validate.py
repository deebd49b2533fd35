"""Evidence that training worked (numbers for the model card).

* Stage 1: on held-out homography pairs of held-out images, mean matching accuracy (MMA) at
  3 px of mutual-nearest-neighbour matches between the top-k keypoints, and repeatability at
  3 px, for pixer_cv's SiLK detector and for ORB on the same pairs.
* Stage 3: Spearman correlation between the one-shot U and the Monte-Carlo variance it
  imitates, on held-out crops; time of one pass vs T Monte-Carlo passes.
"""
from __future__ import annotations

import time
from typing import Dict, Optional

import cv2
import numpy as np
import torch

from ..data.homography import sample_pair, warp_points
from ..data.images import ImageFolder
from ..runtime.pixer import Pixer


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of two arrays (flattened; tied values get their average rank,
    which matters when U saturates at 0 or 1): ``scipy.stats.spearmanr``."""
    from scipy.stats import spearmanr

    return float(spearmanr(np.asarray(a).ravel(), np.asarray(b).ravel()).statistic)


def _pair_scores(det, pair, norm: int, px: float = 3.0) -> tuple[float, float, int]:
    img1, img2 = pair.view1, pair.view2
    if norm == cv2.NORM_HAMMING:
        img1, img2 = (np.round(v * 255).astype(np.uint8) for v in (img1, img2))
    k1, d1 = det.detectAndCompute(img1, None)
    k2, d2 = det.detectAndCompute(img2, None)
    if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
        return 0.0, 0.0, 0
    p1 = cv2.KeyPoint_convert(k1).reshape(-1, 2).astype(np.float64)
    p2 = cv2.KeyPoint_convert(k2).reshape(-1, 2).astype(np.float64)
    matches = cv2.BFMatcher(norm, crossCheck=True).match(d1, d2)
    if matches:
        a = np.array([m.queryIdx for m in matches])
        b = np.array([m.trainIdx for m in matches])
        err = np.linalg.norm(warp_points(pair.H_12, p1[a]) - p2[b], axis=1)
        mma = float((err < px).mean())
    else:
        mma = 0.0
    w1 = warp_points(pair.H_12, p1)
    s = pair.view2.shape[0]
    inside = (w1[:, 0] >= 0) & (w1[:, 0] <= s - 1) & (w1[:, 1] >= 0) & (w1[:, 1] <= s - 1)
    if not inside.any():
        return mma, 0.0, len(matches)
    dist = np.linalg.norm(w1[inside][:, None] - p2[None], axis=2).min(axis=1)
    return mma, float((dist < px).mean()), len(matches)


def stage1_metrics(pixer: Pixer, data: ImageFolder, *, pairs: int = 50, crop: int = 256,
                   top_k: int = 1000, seed: int = 0) -> Dict[str, Dict[str, float]]:
    """MMA@3px and repeatability@3px for SILK (this model) and ORB on the same held-out pairs."""
    from pixer_cv.adapters.silk import SilkDetector

    rng = np.random.default_rng(seed)
    samples = [sample_pair(data[int(rng.integers(len(data)))], crop, rng) for _ in range(pairs)]
    detectors = {"SILK (pixer_cv stage 1)": (SilkDetector(pixer, max_keypoints=top_k, nms_radius=2), cv2.NORM_L2),
                 "ORB": (cv2.ORB_create(top_k), cv2.NORM_HAMMING)}
    out = {}
    for name, (det, norm) in detectors.items():
        scores = np.array([_pair_scores(det, p, norm) for p in samples])
        out[name] = {"mma@3px": float(scores[:, 0].mean()), "repeatability@3px": float(scores[:, 1].mean()),
                     "matches_mean": float(scores[:, 2].mean())}
    return out


def stage3_metrics(pixer: Pixer, bayes_net: torch.nn.Module, v_ref: float, data: ImageFolder, *,
                   crops: int = 24, crop: int = 128, samples: int = 20, seed: int = 0) -> Dict[str, float]:
    """Spearman(U, MC variance) on held-out crops and one-pass vs MC timing."""
    from ..training.stages import mc_variance

    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    xs = torch.from_numpy(np.stack([sample_pair(data[int(rng.integers(len(data)))], crop, rng,
                                                pcfg=None).view1 for _ in range(crops)])[:, None])
    net = pixer.net.eval()
    with torch.inference_mode():
        t0 = time.perf_counter()
        _, unc = net.predict(xs)
        one = time.perf_counter() - t0
    t0 = time.perf_counter()
    var = mc_variance(bayes_net, xs, samples)
    mc = time.perf_counter() - t0
    target = (var / v_ref).clamp(0, 1)
    return {"spearman_u_vs_mc_variance": spearman(unc.numpy(), var.numpy()),
            "mae_u_vs_target": float((unc - target).abs().mean()),
            "one_pass_s": one, "mc_passes_s": mc, "speedup": mc / max(one, 1e-9),
            "mc_samples": samples, "crops": crops}


def _legend(image: np.ndarray, entries: list) -> None:
    """Draw a legend (colour swatch + text per entry) in the bottom-left corner, in place."""
    h = image.shape[0]
    for k, (colour, text) in enumerate(reversed(entries)):
        y = h - 12 - 22 * k
        cv2.rectangle(image, (8, y - 14), (26, y + 2), tuple(int(c) for c in colour), -1)
        cv2.rectangle(image, (8, y - 14), (26, y + 2), (255, 255, 255), 1)
        cv2.putText(image, text, (34, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3)
        cv2.putText(image, text, (34, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)


def heatmaps(pixer: Pixer, image: np.ndarray, path_prefix: str, sigma_t: float = 0.10) -> Dict[str, str]:
    """Write P, U and F overlays of ``image`` as PNGs; returns their paths."""
    from ..policies import Fixed, apply_policy

    f = apply_policy(Fixed(0.0, sigma_t), pixer.featureness(image))
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    out = {}
    for name, m in (("P", f.prob), ("U", f.uncertainty)):
        lo, hi = float(m.min()), float(m.max())
        col = cv2.applyColorMap(np.uint8(255 * (m - lo) / max(hi - lo, 1e-9)), cv2.COLORMAP_JET)
        over = cv2.addWeighted(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), 0.45, col, 0.55, 0)
        cv2.putText(over, f"{name}  [{lo:.3f}, {hi:.3f}]", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                    (255, 255, 255), 2)
        _legend(over, [((128, 0, 0), f"blue: low {name} ({lo:.3f})"), ((0, 0, 128), f"red: high {name} ({hi:.3f})")])
        p = f"{path_prefix}_{name}.png"
        cv2.imwrite(p, over)
        out[name] = p
    keep = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    keep[f.mask == 0] = (keep[f.mask == 0] * 0.3).astype(np.uint8)
    _legend(keep, [((200, 200, 200), f"bright: kept by F (P >= 0, U <= {sigma_t:g}): {100 * f.keep_fraction:.1f} %"),
                   ((60, 60, 60), "dark: dropped")])
    p = f"{path_prefix}_F.png"
    cv2.imwrite(p, keep)
    out["F"] = p
    out["keep_fraction"] = f"{f.keep_fraction:.3f}"
    return out


def load_bayes(run_dir: str, preset: str = "lite", prior_scale: Optional[float] = None,
               init_scale: Optional[float] = None):
    """The stage-2 Bayesian net of a run directory (for MC comparisons); ``prior_scale`` and
    ``init_scale`` default to the values the run was trained with (its ``stage2/run.json``)."""
    import json
    from pathlib import Path

    from ..model.bayesian import to_bayesian
    from ..model.network import build_model
    from .checkpoint import load_checkpoint
    from .trainer import TrainConfig

    run_json = Path(run_dir) / "stage2" / "run.json"
    config = json.loads(run_json.read_text()).get("config", {}) if run_json.is_file() else {}
    if prior_scale is None:
        prior_scale = float(config.get("prior_scale", TrainConfig.prior_scale))
    if init_scale is None:
        init_scale = float(config.get("init_scale", TrainConfig.init_scale))
    state = load_checkpoint(Path(run_dir) / "stage2" / "final.pt")
    bayes = to_bayesian(build_model(preset), prior_scale=prior_scale, init_scale=init_scale)
    bayes.load_state_dict({k[4:]: v for k, v in state["module"].items() if k.startswith("net.")})
    return bayes.eval()


def validate_run(weights: str, run_dir: Optional[str], data_dir: str, *, pairs: int = 50) -> Dict:
    pixer = Pixer.load(weights)
    val = ImageFolder(data_dir, "val", min_side=256)
    result = {"held_out_images": len(val), "stage1": stage1_metrics(pixer, val, pairs=pairs)}
    if run_dir is not None:
        bayes = load_bayes(run_dir, pixer.config.name)
        result["stage3"] = stage3_metrics(pixer, bayes, float(pixer.meta["v_ref"]), val)
    return result
