"""One small loop shared by the three stages: seeded per-step data, atomic checkpoints,
exact resume, optional torchrun/DDP.

Determinism: the batch and the torch RNG of step k are derived from (seed, stage, k, rank),
so a run resumed from a checkpoint at step k produces exactly the losses of an uninterrupted run.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from ..data.homography import sample_pair
from ..data.images import ImageFolder
from ..model.network import PixerNet
from .checkpoint import git_commit, load_checkpoint, save_checkpoint, write_json
from .config import TrainConfig  # noqa: F401  (re-exported)
from .losses import mutual_correspondences
from .stages import Batch, output_grid

STAGE_INDEX = {"stage1": 1, "stage2": 2, "stage3": 3}
"""Stage → the number mixed into its data and RNG seeds."""
MATCHED_STAGES = frozenset({"stage1", "stage2"})
"""Stages trained with the SiLK loss, whose batches need the pairs' cell correspondences
(stage 3 regresses U on single views)."""


def distributed_context() -> tuple[int, int]:
    """(rank, world_size); initialises torch.distributed when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if torch.cuda.is_available() else "gloo")
    return (dist.get_rank(), world) if world > 1 else (0, 1)


def resolve_device(name: str) -> torch.device:
    """The torch device for ``name``: "cpu", "cuda", "cuda:N", or "auto" (CUDA when available).

    Under torchrun, plain "cuda" means this process's GPU (``LOCAL_RANK``). Data sampling always
    runs on the CPU; batches are moved to the device. Results on CUDA are not bit-identical to
    the CPU's (other kernels), but each device is deterministic for a seed up to cuDNN's choices.
    """
    text = str(name).strip().lower()
    if text == "auto":
        text = "cuda" if torch.cuda.is_available() else "cpu"
    try:
        device = torch.device(text)
    except (RuntimeError, ValueError):
        raise ValueError(f"unknown device {name!r}: use 'cpu', 'cuda', 'cuda:N' or 'auto'") from None
    if device.type not in ("cpu", "cuda"):
        raise ValueError(f"device {name!r} is not supported for training: use 'cpu' or 'cuda'")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device {name!r} asked for, but this torch build sees no CUDA GPU "
                             f"(torch {torch.__version__}); use --device cpu")
        if device.index is None:
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        if device.index >= torch.cuda.device_count():
            raise ValueError(f"device {name!r}: only {torch.cuda.device_count()} CUDA device(s) visible")
    return device


def make_batch(data: ImageFolder, net: PixerNet, cfg: TrainConfig, step: int, rank: int = 0) -> Batch:
    """Deterministic batch of homographic pairs for (seed, stage, step, rank)."""
    rng = np.random.default_rng([cfg.seed, STAGE_INDEX[cfg.stage], step, rank])
    hw, stride, offset = output_grid(net, cfg.crop)
    v1, v2, corr = [], [], []
    for _ in range(cfg.batch_size):
        img = data[int(rng.integers(len(data)))]
        pair = sample_pair(img, cfg.crop, rng)
        v1.append(pair.view1)
        v2.append(pair.view2)
        if cfg.stage in MATCHED_STAGES:
            corr.append(mutual_correspondences(pair.H_12, hw, stride, offset, pair.valid1, pair.valid2))
    to_t = lambda vs: torch.from_numpy(np.stack(vs)[:, None])
    return Batch(x1=to_t(v1), x2=to_t(v2), corr=corr)


class Trainer:
    """Runs one stage module to ``cfg.steps`` with checkpoints in ``out/<stage>/``."""

    def __init__(self, cfg: TrainConfig, module: nn.Module, net: PixerNet, data: ImageFolder,
                 param_groups: Optional[List[dict]] = None, state_extra: Optional[dict] = None) -> None:
        self.cfg, self.module, self.net, self.data = cfg, module, net, data
        self.rank, self.world = distributed_context()
        self.device = resolve_device(cfg.device)
        module.to(self.device)  # in place: the parameters in param_groups stay the same objects
        groups = param_groups or [{"params": [p for p in module.parameters() if p.requires_grad]}]
        self.optimizer = torch.optim.Adam(groups, lr=cfg.lr)
        self.dir = Path(cfg.out) / cfg.stage
        self.step = 0
        self.state_extra = dict(state_extra or {})
        self.wall_s = 0.0
        self.losses: List[float] = []
        self.model_for_step: nn.Module = module
        if self.world > 1:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.model_for_step = nn.parallel.DistributedDataParallel(module, device_ids=ids)

    # -------------------------------------------------------------- checkpoints
    @property
    def latest(self) -> Path:
        return self.dir / "latest.pt"

    def _state(self) -> dict:
        return {"stage": self.cfg.stage, "step": self.step, "module": self.module.state_dict(),
                "optimizer": self.optimizer.state_dict(), "config": asdict(self.cfg),
                "wall_s": self.wall_s, "extra": self.state_extra}

    def save(self, name: str = "latest.pt") -> None:
        if self.rank != 0:
            return
        save_checkpoint(self.dir / name, self._state())
        if name == "latest.pt":
            self.saved_step = self.step
        write_json(self.dir / "run.json", {"config": asdict(self.cfg), "git_commit": git_commit(),
                                          "data": self.data.summary(), "step": self.step,
                                          "wall_s": round(self.wall_s, 1),
                                          "last_loss": self.losses[-1] if self.losses else None,
                                          "extra": self.state_extra})

    def resume(self) -> None:
        state = load_checkpoint(self.latest)
        if state.get("stage") != self.cfg.stage:
            raise ValueError(f"{self.latest} is a {state.get('stage')} checkpoint, not {self.cfg.stage}")
        try:
            self.module.load_state_dict(state["module"])
            self.optimizer.load_state_dict(state["optimizer"])
        except (RuntimeError, ValueError, KeyError) as exc:
            raise ValueError(f"{self.latest} does not match this configuration: {exc}") from None
        self.step = int(state["step"])
        self.wall_s = float(state.get("wall_s", 0.0))
        self.state_extra.update(state.get("extra", {}))

    # -------------------------------------------------------------- loop
    def train_step(self, step: int) -> Dict[str, float]:
        torch.manual_seed((self.cfg.seed * 1_000_003 + STAGE_INDEX[self.cfg.stage] * 7919 + step) * 31
                          + self.rank)
        batch = make_batch(self.data, self.net, self.cfg, step, self.rank).to(self.device)
        self.module.train()
        loss, logs = self.model_for_step(batch)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return logs

    def run(self, progress: bool = True, on_step: Optional[Callable[[int, dict], None]] = None) -> dict:
        from tqdm import tqdm

        cfg = self.cfg
        self.dir.mkdir(parents=True, exist_ok=True)
        bar = tqdm(total=cfg.steps, initial=self.step, desc=cfg.stage, unit="step",
                   disable=not progress or self.rank != 0, dynamic_ncols=True)
        started = time.monotonic()
        wall0 = self.wall_s
        log = open(self.dir / "log.jsonl", "a") if self.rank == 0 else None
        stopped_early = False
        try:
            while self.step < cfg.steps:
                logs = self.train_step(self.step)
                self.step += 1
                self.wall_s = wall0 + time.monotonic() - started
                self.losses.append(logs["loss"])
                if log:
                    log.write(json.dumps({"step": self.step, **logs}) + "\n")
                    log.flush()
                bar.update(1)
                bar.set_postfix(loss=f"{logs['loss']:.4f}")
                if on_step:
                    on_step(self.step, logs)
                out_of_time = cfg.max_minutes is not None and self.wall_s - wall0 > cfg.max_minutes * 60
                if self.step % cfg.ckpt_every == 0 or self.step == cfg.steps or out_of_time:
                    self.save()
                if out_of_time:
                    stopped_early = True
                    break
        finally:
            bar.close()
            if log:
                log.close()
        self.state_extra["stopped_early_by_time_limit"] = stopped_early
        self.save()
        self.save("final.pt")
        return {"stage": cfg.stage, "steps": self.step, "wall_s": self.wall_s,
                "last_loss": self.losses[-1] if self.losses else None}
