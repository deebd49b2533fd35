"""Build each stage from its predecessors' ``final.pt``, run it, export inference weights."""
from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
import torch

from ..data.images import ImageFolder
from ..model.bayesian import BayesConv2d, to_bayesian
from ..model.network import build_model
from ..registry import Registry
from ..runtime.weights import save_weights
from .checkpoint import git_commit, load_checkpoint
from .stages import U_TARGETS, Stage1, Stage2, Stage3, mc_raw
from .trainer import Trainer, TrainConfig, make_batch, resolve_device

STAGES = ("stage1", "stage2", "stage3")
WEIGHTS_NAME = "pixer_weights.pt"


def _check_out_dir(cfg: TrainConfig, resume: bool, force: bool) -> None:
    stage_dir = Path(cfg.out) / cfg.stage
    if (stage_dir / "latest.pt").exists() and not (resume or force):
        raise FileExistsError(
            f"{stage_dir} already holds a run; pass --resume to continue it or --force to start over"
        )
    if force and stage_dir.exists():
        for name in ("latest.pt", "final.pt", "log.jsonl", "run.json"):
            (stage_dir / name).unlink(missing_ok=True)


def _final_module_state(out: str, stage: str) -> dict:
    path = Path(out) / stage / "final.pt"
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: run `pixer-cv train {stage}` first")
    return load_checkpoint(path)


def _strip(state: Dict[str, torch.Tensor], prefix: str) -> Dict[str, torch.Tensor]:
    return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}


@dataclass(frozen=True)
class Stage:
    """One training stage: how it is built from its predecessors and what its summary adds.

    Attributes:
        name: ``stage1`` … ``stage3`` (the run sub-folder).
        build: ``(cfg, data, net) -> (module, trained net, param groups or None, state extra)``;
            ``net`` is the freshly built (seeded) preset network.
        summarize: ``(cfg, net, trainer, summary) -> None`` adds stage-specific numbers.
        fields: the :class:`TrainConfig` fields this stage reads beyond the common ones
            (documentation and CLI help).
    """

    name: str
    build: Callable[..., Tuple[Any, Any, Optional[list], dict]]
    summarize: Callable[..., None] = lambda cfg, net, trainer, summary: None
    fields: Tuple[str, ...] = ()


def _build_stage1(cfg: TrainConfig, data: ImageFolder, net):
    extra = init_from_weights(net, cfg.init, cfg.preset) if cfg.init else {}
    return Stage1(net), net, None, extra


def _from_stage1(cfg: TrainConfig, net):
    if cfg.init:
        raise ValueError("--init applies to stage 1 only (stages 2 and 3 start from the run's stage 1)")
    net.load_state_dict(_strip(_final_module_state(cfg.out, "stage1")["module"], "net."))
    return to_bayesian(net, prior_scale=cfg.prior_scale, init_scale=cfg.init_scale)


def _build_stage2(cfg: TrainConfig, data: ImageFolder, net):
    bayes = _from_stage1(cfg, net)
    module = Stage2(bayes, n_data=len(data), kl_weight=cfg.kl_weight)
    rho = [p for n, p in module.named_parameters() if n.endswith("weight_rho")]
    rest = [p for n, p in module.named_parameters() if p.requires_grad and not n.endswith("weight_rho")]
    return module, bayes, [{"params": rest, "lr": cfg.lr}, {"params": rho, "lr": cfg.rho_lr}], {}


def _summarize_stage2(cfg, net, trainer, summary) -> None:
    summary["mean_sigma_ratio"] = float(np.mean([
        float((m.weight_sigma.detach() / m.prior_sigma).mean()) for m in net.modules()
        if isinstance(m, BayesConv2d)]))


def _build_stage3(cfg: TrainConfig, data: ImageFolder, net):
    bayes = _from_stage1(cfg, net)
    bayes.load_state_dict(_strip(_final_module_state(cfg.out, "stage2")["module"], "net."))
    v_ref = (1.0 if cfg.u_target == "relative-variance" and cfg.u_at_median is None
             else calibrate_variance(bayes, data, cfg))
    return (Stage3(net, bayes, v_ref=v_ref, samples=cfg.mc_samples, u_target=cfg.u_target), net, None,
            {"v_ref": v_ref})


def _summarize_stage3(cfg, net, trainer, summary) -> None:
    if trainer.rank == 0:
        summary["weights"] = str(export_weights(cfg, net, trainer.state_extra))


STAGE_REGISTRY: Registry[Stage] = Registry("training stage")
for _stage in (
    Stage("stage1", _build_stage1, fields=("init",)),
    Stage("stage2", _build_stage2, _summarize_stage2,
          fields=("kl_weight", "prior_scale", "init_scale", "rho_lr")),
    Stage("stage3", _build_stage3, _summarize_stage3,
          fields=("prior_scale", "init_scale", "mc_samples", "v_ref_quantile", "u_target", "u_at_median",
                  "u_median_over")),
):
    STAGE_REGISTRY.register(_stage.name, _stage)


def build_stage(cfg: TrainConfig, data: ImageFolder):
    """(module, net, param_groups, extra) for ``cfg.stage``; initialisation seeded by ``cfg.seed``."""
    stage = STAGE_REGISTRY.get(cfg.stage)
    torch.manual_seed(cfg.seed)
    return stage.build(cfg, data, build_model(cfg.preset))


def init_from_weights(net, path: str, preset: str) -> dict:
    """Load an inference weight file (e.g. the shipped ``lite_default.pt``) into ``net`` to
    fine-tune it; returns provenance for ``run.json`` (path, sha256, the file's own meta)."""
    import hashlib

    from ..runtime.weights import read_weights

    payload = read_weights(path)
    if payload["preset"] != preset:
        raise ValueError(f"--init {path} holds preset {payload['preset']!r}, this run trains {preset!r}")
    try:
        net.load_state_dict(payload["state_dict"], strict=True)
    except RuntimeError as exc:
        raise ValueError(f"--init {path} does not fit preset {preset!r}: {str(exc).splitlines()[0]}") from None
    sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return {"init": {"path": str(path), "sha256": sha, "meta_stages": payload.get("meta", {}).get("stages")}}


def calibrate_variance(bayes, data: ImageFolder, cfg: TrainConfig, batches: int = 4) -> float:
    """The scale that maps the per-cell MC quantity of ``cfg.u_target`` to U, on fixed training
    crops: its ``cfg.v_ref_quantile`` quantile (U = 1 there), or, with ``cfg.u_at_median``,
    median / u_at_median (U = u_at_median at the median cell: e.g. 0.10 makes the paper's
    σ_t = 0.10 keep the more certain half of the training images' area)."""
    calib = dataclasses.replace(cfg, stage="stage3", seed=cfg.seed + 10_000)
    device = resolve_device(cfg.device)
    bayes.to(device)
    torch.manual_seed(cfg.seed + 10_000)
    values, means = [], []
    for b in range(batches):
        x = make_batch(data, bayes, calib, b).x1.to(device)
        raw_b, mean_b = mc_raw(bayes, x, cfg.mc_samples, cfg.u_target, with_mean=True)
        values.append(raw_b.flatten().cpu())
        means.append(mean_b.flatten().cpu())
    raw = torch.cat(values)
    if cfg.u_median_over not in ("all", "featureful"):
        raise ValueError(f"u_median_over must be 'all' or 'featureful', got {cfg.u_median_over!r}")
    if cfg.u_at_median is not None:
        if cfg.u_median_over == "featureful":
            p = torch.cat(means)
            raw = raw[p >= torch.quantile(p, 0.75)]
        v = float(torch.quantile(raw, 0.5)) / float(cfg.u_at_median)
    else:
        v = float(torch.quantile(raw, cfg.v_ref_quantile))
    return max(v, 1e-12)


def _redone(saved: int, step: int) -> str:
    """What ``--resume`` redoes after an interruption at ``step`` with a checkpoint at ``saved``."""
    if step <= saved:
        return ""
    return f" and redoes step {step}" if step == saved + 1 else f" and redoes steps {saved + 1}–{step}"


def _say(text: str) -> None:
    print(f"pixer-cv train: {text}", file=sys.stderr, flush=True)


def run_stage(cfg: TrainConfig, *, resume: bool = False, force: bool = False,
              progress: bool = True, data: Optional[ImageFolder] = None,
              say: Callable[[str], None] = _say) -> dict:
    """Train one stage; returns a summary dict. Stage 3 also exports the inference weights.

    ``say`` gets one line when a run resumes (from which checkpoint and step) and when it is
    interrupted (Ctrl-C: where its checkpoint is and what ``--resume`` will redo); the
    interruption is then raised again."""
    if cfg.stage not in STAGE_REGISTRY:
        raise ValueError(f"stage must be one of {STAGES}, got {cfg.stage!r}")
    _check_out_dir(cfg, resume, force)
    data = data or ImageFolder(cfg.data, "train", min_side=cfg.crop, max_images=cfg.max_images)
    module, net, groups, extra = build_stage(cfg, data)
    trainer = Trainer(cfg, module, net, data, param_groups=groups, state_extra=extra)
    trainer.saved_step = None
    if resume and trainer.latest.exists():
        trainer.resume()
        trainer.saved_step = trainer.step
        say(f"{cfg.stage}: resuming from {trainer.latest} at step {trainer.step} of {cfg.steps}")
    elif resume:
        say(f"{cfg.stage}: no checkpoint at {trainer.latest}: starting from step 0")
    try:
        summary = trainer.run(progress=progress)
    except KeyboardInterrupt:
        if trainer.saved_step is None:
            say(f"{cfg.stage}: interrupted at step {trainer.step} of {cfg.steps} before its first "
                f"checkpoint (every {cfg.ckpt_every} steps): nothing saved, a rerun starts from step 0")
        else:
            say(f"{cfg.stage}: interrupted at step {trainer.step} of {cfg.steps}; its checkpoint "
                f"{trainer.latest} holds step {trainer.saved_step}: --resume continues from there"
                + _redone(trainer.saved_step, trainer.step))
        raise
    STAGE_REGISTRY.get(cfg.stage).summarize(cfg, net, trainer, summary)
    return summary


def export_weights(cfg: TrainConfig, net, extra: dict) -> Path:
    """Inference weights = stage-1 net + trained uncertainty head, with provenance meta."""
    runs = {}
    for stage in STAGES:
        run = Path(cfg.out) / stage / "run.json"
        if run.exists():
            runs[stage] = json.loads(run.read_text())
    meta = {"preset": cfg.preset, "git_commit": git_commit(), "v_ref": extra.get("v_ref"),
            "u_target": cfg.u_target,
            "u_definition": U_TARGETS[cfg.u_target] + (
                (" (v_ref = median / %.2f: U = %.2f at the median %straining cell)"
                 % (cfg.u_at_median, cfg.u_at_median, "featureful " if cfg.u_median_over == "featureful" else ""))
                if cfg.u_at_median is not None else
                "" if cfg.u_target == "relative-variance" else " (v_ref_quantile %.2f)" % cfg.v_ref_quantile),
            "stages": {s: {"steps": r.get("step"), "wall_s": r.get("wall_s"),
                           "last_loss": r.get("last_loss")} for s, r in runs.items()}}
    return save_weights(Path(cfg.out) / WEIGHTS_NAME, cfg.preset, net.state_dict(), meta)
