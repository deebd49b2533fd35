"""Training the utility head (issue #27): per-keypoint geometric labels → a dense utility map.

The backbone, the keypoint head (P) and the uncertainty head (U) stay as they are (the paper's
P and U); only :class:`pixer_cv.model.network.UtilityHead` learns. Its target at a keypoint
pixel is the keypoint's utility label (:mod:`pixer_cv.data.utility_labels`: 1 = its ratio-test
match to a partner frame is ground-truth-correct), averaged over the label's offsets. The loss
is BCE, balanced (positives weighted by negatives / positives over the training set). The
logit map is sampled at keypoint pixels exactly as the runtime samples the coarse maps
(bilinear, half-pixel centres, edge-clamped: :meth:`pixer_cv.runtime.pixer.CoarseMaps.at`).

With the backbone frozen its features are computed once per frame and kept (float16), so a
step costs only the head: minutes on a laptop CPU.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
import torch.nn.functional as F

from ..runtime.preprocess import pad_for_network, pixel_index, to_grey_float


@dataclass
class UtilityFrame:
    """One labelled frame, ready for the head.

    Attributes:
        features: (1, C, h, w) float16 frozen backbone features (cropped to the heads' size).
        prob: (1, 1, h, w) float16 P.
        grid: (1, 1, N, 2) float32 keypoint pixels in ``grid_sample`` coordinates.
        target: (N,) float32 label in [0, 1]; group: a name (sequence) for the split.
        frame: frame index in its sequence.
    """

    features: torch.Tensor
    prob: torch.Tensor
    grid: torch.Tensor
    target: torch.Tensor
    group: str
    frame: int


def sample_grid(points: np.ndarray, hw: Tuple[int, int], net_hw: Tuple[int, int]) -> torch.Tensor:
    """(N, 2) (x, y) image points → (1, 1, N, 2) ``grid_sample`` coordinates (align_corners=False)
    of their *pixels* (the runtime's pixel-centre rule) in a map covering the padded input."""
    rows, cols = pixel_index(np.asarray(points, np.float64).reshape(-1, 2), hw)
    gx = 2.0 * (cols + 0.5) / net_hw[1] - 1.0
    gy = 2.0 * (rows + 0.5) / net_hw[0] - 1.0
    return torch.from_numpy(np.stack([gx, gy], axis=1).astype(np.float32)).view(1, 1, -1, 2)


def sample_logits(logits: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """(1, 1, h, w) map sampled at a (1, 1, N, 2) grid → (N,) (bilinear, edge-clamped)."""
    return F.grid_sample(logits, grid, mode="bilinear", padding_mode="border",
                         align_corners=False).view(-1)


def frame_target(labels: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(N, K) int8 labels (1 / 0 / −1 = none) → (target (M,) float32 = mean over the offsets
    that have a partner, bool (N,) which keypoints have any)."""
    lab = np.asarray(labels, np.float32)
    valid = lab >= 0
    has = valid.any(axis=1)
    total = np.where(valid, lab, 0.0).sum(axis=1)
    count = valid.sum(axis=1)
    return (total[has] / count[has]).astype(np.float32), has


@torch.no_grad()
def prepare_frames(net: Any, sequence: Any, labelled: Sequence[Any], group: str) -> List[UtilityFrame]:
    """Run the frozen network once per labelled frame (several detectors' labels of one frame
    are merged into one target vector).

    Args:
        net: a ``PixerNet`` (eval mode).
        sequence: the :class:`~pixer_cv.data.sequences.Sequence` the labels came from.
        labelled: :class:`~pixer_cv.data.utility_labels.FrameLabels` (any detectors); a
            frame whose ``extra["target"]`` is set ((N,) in [0, 1], −1 = none) uses it instead
            of the mean of its labels.
        group: the sequence's name (held-out split by frame index within it).
    """
    by_frame: Dict[int, List[Any]] = {}
    for f in labelled:
        by_frame.setdefault(int(f.frame), []).append(f)
    out: List[UtilityFrame] = []
    crop = getattr(net, "_crop", lambda t: t)
    for i in sorted(by_frame):
        image = sequence.image(i)
        padded = pad_for_network(to_grey_float(image), net.config)
        x = torch.from_numpy(np.ascontiguousarray(padded))[None, None]
        res = net(x)
        prob = torch.sigmoid(res.logits)
        pts, tgt = [], []
        for f in by_frame[i]:
            if "target" in f.extra:  # a target of its own (pixer_cv.data.step_labels)
                tgt_all = np.asarray(f.extra["target"], np.float32)
                has = tgt_all >= 0
                t = tgt_all[has]
            else:
                t, has = frame_target(f.labels)
            pts.append(np.asarray(f.points)[has])
            tgt.append(t)
        points = np.concatenate(pts) if pts else np.zeros((0, 2))
        if not len(points):
            continue
        out.append(UtilityFrame(crop(res.features).half(), prob.half(),
                                sample_grid(points, image.shape[:2], padded.shape),
                                torch.from_numpy(np.concatenate(tgt)), group, i))
    return out


def split_held_out(frames: Sequence[UtilityFrame], fraction: float = 0.2
                   ) -> Tuple[List[UtilityFrame], List[UtilityFrame]]:
    """(held-in, held-out): the last ``fraction`` of each group's frames (by frame index) are
    held out — later frames of the same sequence, never seen in training."""
    held_in, held_out = [], []
    for group in sorted({f.group for f in frames}):
        mine = sorted((f for f in frames if f.group == group), key=lambda f: f.frame)
        cut = int(round(len(mine) * (1.0 - fraction)))
        held_in += mine[:cut]
        held_out += mine[cut:]
    return held_in, held_out


def auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """ROC AUC of ``scores`` for binary ``labels`` (> ½ = positive; ties share ranks)."""
    s = np.asarray(scores, np.float64)
    y = np.asarray(labels) > 0.5
    npos, nneg = int(y.sum()), int((~y).sum())
    if npos == 0 or nneg == 0:
        return float("nan")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s))
    sorted_s = s[order]
    # average ranks over ties
    _, first, counts = np.unique(sorted_s, return_index=True, return_counts=True)
    avg = first + (counts - 1) / 2.0 + 1.0
    ranks[order] = np.repeat(avg, counts)
    return float((ranks[y].sum() - npos * (npos + 1) / 2.0) / (npos * nneg))


@torch.no_grad()
def evaluate(head: Any, frames: Sequence[UtilityFrame]) -> Dict[str, float]:
    """Label AUC and mean BCE of ``head`` on ``frames`` (keypoints pooled)."""
    scores, targets = [], []
    for f in frames:
        logits = head(f.features.float(), f.prob.float())
        scores.append(sample_logits(logits, f.grid).numpy())
        targets.append(f.target.numpy())
    if not scores:
        return {"auc": float("nan"), "bce": float("nan"), "keypoints": 0}
    s, t = np.concatenate(scores), np.concatenate(targets)
    bce = float(F.binary_cross_entropy_with_logits(torch.from_numpy(s), torch.from_numpy(t)))
    return {"auc": auc(s, t), "bce": bce, "keypoints": int(len(t))}


@dataclass
class UtilityConfig:
    """Training settings of the head.

    Attributes:
        steps: optimiser steps; batch: frames per step; lr / weight_decay: AdamW.
        hidden / context_channels / dilation: :class:`~pixer_cv.model.network.UtilityHead`.
        grid_rows / grid_cols: its learnable position table
            (:class:`~pixer_cv.model.network.PositionGrid`; 0 = none). Trained without weight decay.
        seed: torch seed (batches: ``numpy.random.default_rng([seed, step])``, so a resumed run
            draws what an uninterrupted one would).
    """

    steps: int = 1500
    batch: int = 8
    lr: float = 3e-3
    weight_decay: float = 1e-4
    hidden: int = 16
    context_channels: int = 8
    dilation: int = 8
    grid_rows: int = 0
    grid_cols: int = 0
    seed: int = 0
    log: List[Dict[str, float]] = field(default_factory=list)

    def arch(self) -> Dict[str, int]:
        arch = {"hidden": int(self.hidden), "context_channels": int(self.context_channels),
                "dilation": int(self.dilation)}
        if self.grid_rows > 0 and self.grid_cols > 0:
            arch.update(grid_rows=int(self.grid_rows), grid_cols=int(self.grid_cols))
        return arch


def train_head(net: Any, frames: Sequence[UtilityFrame], config: UtilityConfig,
               progress: Optional[Callable[[int, float], None]] = None, *,
               resume: Optional[Dict[str, Any]] = None,
               checkpoint: Optional[Callable[[Dict[str, Any]], None]] = None,
               checkpoint_every: int = 100, max_seconds: Optional[float] = None,
               select_on: Optional[Sequence[UtilityFrame]] = None) -> Dict[str, Any]:
    """Attach a fresh utility head to ``net`` and train it on ``frames`` (backbone frozen).

    Args:
        resume: a state ``checkpoint`` was called with: training goes on from it.
        checkpoint: called with the training state (head, optimiser, scheduler, step, curve)
            every ``checkpoint_every`` steps and when the run stops early.
        max_seconds: stop after this much training time (the record says so).
        select_on: frames (held out) whose label AUC is measured every ``checkpoint_every``
            steps and at the end: the head kept is the one with the best (early stopping).

    Returns:
        {"steps", "wall_s", "pos_weight", "last_loss", "loss_curve", "stopped_early",
        "selected_step", "selection_curve"} (the head stays on ``net``).
    """
    torch.manual_seed(int(config.seed))
    head = net.add_utility_head(**config.arch())
    head.train()
    targets = torch.cat([f.target for f in frames])
    pos = float(targets.sum())
    neg = float(len(targets) - pos)
    pos_weight = torch.tensor(neg / max(pos, 1.0))
    table = [p for n, p in head.named_parameters() if n.startswith("position.")]
    rest = [p for n, p in head.named_parameters() if not n.startswith("position.")]
    groups = [{"params": rest}] + ([{"params": table, "weight_decay": 0.0}] if table else [])
    opt = torch.optim.AdamW(groups, lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, int(config.steps)))
    start, curve, wall0 = 0, [], 0.0
    if resume is not None:
        head.load_state_dict(resume["head"])
        opt.load_state_dict(resume["optimizer"])
        sched.load_state_dict(resume["scheduler"])
        start, curve, wall0 = int(resume["step"]), [tuple(c) for c in resume["curve"]], float(resume["wall_s"])
    t0, loss_v, stopped = time.time(), float("nan"), False

    best: Dict[str, Any] = {"auc": -1.0, "step": None, "head": None, "curve": []}
    if resume is not None and resume.get("best") is not None:
        best = dict(resume["best"])

    def state(step: int) -> Dict[str, Any]:
        return {"head": head.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                "step": step, "curve": [list(c) for c in curve], "wall_s": wall0 + time.time() - t0,
                "best": best}

    def consider(step: int) -> None:
        if not select_on:
            return
        head.eval()
        score = evaluate(head, select_on)["auc"]
        head.train()
        best["curve"] = list(best["curve"]) + [[step, round(float(score), 4)]]
        if score > best["auc"]:
            best.update(auc=float(score), step=step,
                        head={k: v.detach().clone() for k, v in head.state_dict().items()})

    step = finished = start
    try:
        for step in range(start, int(config.steps)):
            if max_seconds is not None and wall0 + time.time() - t0 > float(max_seconds):
                stopped = True
                break
            rng = np.random.default_rng([int(config.seed), step])
            idx = rng.choice(len(frames), size=min(int(config.batch), len(frames)), replace=False)
            loss = torch.zeros(())
            for i in idx:
                f = frames[int(i)]
                logit = sample_logits(head(f.features.float(), f.prob.float()), f.grid)
                loss = loss + F.binary_cross_entropy_with_logits(logit, f.target, pos_weight=pos_weight)
            loss = loss / len(idx)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            finished = step + 1
            loss_v = float(loss.detach())
            if step % 50 == 0 or step == int(config.steps) - 1:
                curve.append((step, loss_v))
                if progress is not None:
                    progress(step, loss_v)
            if (step + 1) % int(checkpoint_every) == 0:
                consider(step + 1)
                if checkpoint is not None:
                    checkpoint(state(step + 1))
        else:
            step = int(config.steps)
    except KeyboardInterrupt:
        if checkpoint is not None:  # Ctrl-C: the steps finished are saved, then stop
            checkpoint(state(finished))
        raise
    if step % int(checkpoint_every) != 0 or step == start:
        consider(step)
    if stopped and checkpoint is not None:
        checkpoint(state(step))
    if best["head"] is not None:
        head.load_state_dict(best["head"])
    head.eval()
    return {"steps": int(step), "wall_s": round(wall0 + time.time() - t0, 1),
            "pos_weight": round(float(pos_weight), 4), "last_loss": loss_v, "loss_curve": curve,
            "stopped_early": stopped, "selected_step": best["step"], "selection_curve": best["curve"]}
