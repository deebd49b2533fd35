"""``pixer-cv calibrate`` (issue #28): a rig learns its own keypoint utility from its own
unposed footage, in minutes on a CPU.

1. **Labels** (:mod:`pixer_cv.data.ransac_labels`): the over-detected candidates of the chosen
   detector(s) — what the count-preserving policy chooses from — labelled by whether their
   ratio-test match to a later frame is an inlier of the RANSAC two-view geometry, at frame
   offsets chosen from the footage's motion. No pose is read, ever.
2. **Head**: the shipped backbone, P and U stay frozen (the paper's maps); a fresh
   :class:`~pixer_cv.model.network.UtilityHead` with a learnable position table
   (:class:`~pixer_cv.model.network.PositionGrid`) is trained on the labels with balanced BCE
   (:func:`pixer_cv.training.utility.train_head`). The last ``held_out`` fraction of the frames
   (in time) is held out: the head kept is the step with the best held-out label AUC (early
   stopping; so that AUC is optimistic), reported beside a position-only table fitted on the
   same held-in labels (the ``position-prior`` control's statistic).
3. **Weights**: the shipped P/U with the head, and a model card in their meta
   (``meta["utility_head"]``): footage, frames, offsets, labels, positive rate, steps, wall
   time, loss, held-in / held-out AUC, and the policy ``auto`` uses with them
   (:data:`CALIBRATED_POLICY`).

Work in progress lives in ``<out>.calib/`` (labels per detector, the training checkpoint): a
killed or interrupted run started again with the same settings resumes there.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..data.ransac_labels import FootageError, RansacLabelConfig, label_footage
from ..data.utility_labels import FrameLabels, load_labels, save_labels
from ..policies import AUTO_UTILITY

PathLike = Union[str, Path]

CALIBRATED_POLICY = AUTO_UTILITY
"""What ``auto`` means with calibrated weights (:data:`pixer_cv.policies.AUTO_UTILITY`),
written into their card."""

MIN_LABELLED = 2000
"""Fewer labelled keypoints (with a verdict) than this: refused, too little to learn from."""

MIN_LABELLED_FRAMES = 5
"""``max_labelled_frames`` below this is refused: a held-out fifth needs a frame of its own
and the head frames to learn from."""

DEFAULT_MINUTES = 5.0
"""The training time cap, the one default of the CLI and :class:`CalibrateConfig`."""


@dataclass
class CalibrateConfig:
    """Settings of one calibration.

    Attributes:
        detectors: feature types whose candidates are labelled (``pixer_cv.features`` names).
        pool: over-detection factor of the labelled candidates (the policy's).
        labels: :class:`~pixer_cv.data.ransac_labels.RansacLabelConfig`.
        max_labelled_frames: label every k-th frame so that at most this many are labelled.
        steps / minutes: training stops at whichever comes first.
        held_out: the last fraction of the labelled frames, held out for the AUC.
        grid: (rows, cols) of the position table.
        seed: training seed (labels: ``labels.seed``).
    """

    detectors: Tuple[str, ...] = ("ORB",)
    pool: float = 1.5
    labels: RansacLabelConfig = field(default_factory=RansacLabelConfig)
    max_labelled_frames: int = 300
    steps: int = 1500
    minutes: float = DEFAULT_MINUTES
    held_out: float = 0.2
    grid: Tuple[int, int] = (8, 16)
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.detectors:
            raise ValueError("name at least one detector")
        if not float(self.pool) >= 1.0:
            raise ValueError(f"pool must be >= 1, got {self.pool}")
        if int(self.max_labelled_frames) < MIN_LABELLED_FRAMES or int(self.steps) < 1 or not float(self.minutes) > 0:
            raise ValueError(f"need max_labelled_frames >= {MIN_LABELLED_FRAMES}, steps >= 1, minutes > 0")
        if not 0.0 < float(self.held_out) < 1.0:
            raise ValueError(f"held_out must be in (0, 1), got {self.held_out}")
        if len(self.grid) != 2 or min(int(g) for g in self.grid) < 1:
            raise ValueError(f"grid must be (rows, cols) >= 1, got {self.grid}")


def _digest(obj: Any) -> str:
    return hashlib.blake2b(json.dumps(obj, sort_keys=True, default=str).encode(), digest_size=6).hexdigest()


def label_stride(n_frames: int, config: CalibrateConfig) -> int:
    """The labelling stride: the configured one, raised so at most ``max_labelled_frames``
    frames are labelled."""
    need = int(np.ceil(max(n_frames - 1, 1) / int(config.max_labelled_frames)))
    return max(int(config.labels.stride), need)


def build_labels(footage: Any, config: CalibrateConfig, work: Path,
                 progress: Optional[Callable[[str, int, int], None]] = None
                 ) -> Tuple[List[FrameLabels], Dict[str, Any]]:
    """Label every detector's candidates on ``footage`` (cached per detector in ``work``). The
    offsets are chosen from the first detector's matches and used for every detector.

    Returns:
        (frames of all detectors, {detector: label info}).
    """
    stride = label_stride(len(footage), config)
    cfg = RansacLabelConfig(**{**asdict(config.labels), "stride": stride})
    content = footage.content_digest()  # what the images are, not where (issue #35)
    frames: List[FrameLabels] = []
    infos: Dict[str, Any] = {}
    for n, name in enumerate(config.detectors):
        if n == 1 and cfg.offsets is None:  # the footage's motion, measured once (first detector)
            cfg = RansacLabelConfig(**{**asdict(cfg), "offsets": tuple(infos[config.detectors[0].upper()]["offsets"])})
        key = _digest({"labels": asdict(cfg), "pool": config.pool, "detector": name.upper(),
                       "content": content})
        path = work / f"labels_{name.upper()}_{key}.npz"
        if path.is_file():
            mine, meta = load_labels(path)
            info = meta["info"]
        else:
            try:
                mine, info = _label_one(footage, name, cfg, config.pool, path, stride, progress)
            except KeyboardInterrupt as exc:  # the detectors before this one are complete
                exc.kept = "; ".join([f"the labels for {d} in {work / i['file']}" for d, i in infos.items()]  # type: ignore[attr-defined]
                                     + [getattr(exc, "kept", "")]).strip("; ")
                raise
        infos[name.upper()] = {**info, "labelled_frames": len(mine), **label_stats(mine), "file": path.name}
        frames += mine
    return frames, infos


CHECKPOINT_FRAMES = 5
"""Labelling saves its finished frames this often (a killed run loses at most these)."""


def _label_one(footage: Any, name: str, cfg: RansacLabelConfig, pool: float, path: Path, stride: int,
               progress: Optional[Callable[[str, int, int], None]]) -> Tuple[List[FrameLabels], Dict[str, Any]]:
    """One detector's labels, resumable: the frames finished so far are saved to
    ``<path>.partial.npz`` (with the offsets) every :data:`CHECKPOINT_FRAMES` frames and on
    Ctrl-C / SIGTERM, atomically; the next run labels only the rest."""
    from .. import features
    from ..overdetect import OverDetector

    det = features.create(name)
    if float(pool) > 1.0:
        det = OverDetector(det, float(pool), widen=True)  # as the calibrated policy
    partial = path.with_name(path.stem + ".partial.npz")
    done: List[FrameLabels] = []
    if partial.is_file():
        done, meta = load_labels(partial)
        cfg = RansacLabelConfig(**{**asdict(cfg), "offsets": tuple(meta["offsets"])})
    total = len(range(0, len(footage) - 1, stride))
    count = [len(done)]

    def tick(k: int) -> None:
        count[0] += k
        if progress is not None:
            progress(name.upper(), count[0], total)

    def keep(frames: List[FrameLabels], offsets: Tuple[int, ...]) -> None:
        save_labels(frames, partial, {"offsets": list(offsets), "detector": name.upper()})

    try:
        mine, info = label_footage(footage, det, cfg, progress=tick, done=done, checkpoint=keep,
                                   checkpoint_every=CHECKPOINT_FRAMES)
    except KeyboardInterrupt as exc:
        finished = getattr(exc, "labelled", None)
        if finished and getattr(exc, "offsets", None) is not None:
            keep(finished, exc.offsets)
        kept = len(finished or done)
        exc.kept = (f"the labels of {kept} of {total} frames for {name.upper()} in {partial}" if kept
                    else f"no labels for {name.upper()} yet")  # type: ignore[attr-defined]
        raise
    save_labels(mine, path, {"info": info, "detector": name.upper()})
    if partial.is_file():
        partial.unlink()
    return mine, info


def label_stats(frames: Sequence[FrameLabels]) -> Dict[str, Any]:
    """{"keypoints", "labelled", "positive_rate"} of labelled frames (a keypoint is labelled
    when at least one offset gave a verdict)."""
    if not frames:
        return {"keypoints": 0, "labelled": 0, "positive_rate": float("nan")}
    lab = np.concatenate([f.labels for f in frames])
    valid = lab >= 0
    has = valid.any(axis=1)
    rate = float((lab[valid] == 1).mean()) if valid.any() else float("nan")
    return {"keypoints": int(len(lab)), "labelled": int(has.sum()), "positive_rate": round(rate, 4)}


def _position_auc(held_in: Sequence[FrameLabels], held_out: Sequence[FrameLabels],
                  grid: Tuple[int, int]) -> float:
    """Held-out label AUC of a position-only table fitted on the held-in labels."""
    from ..eval.position_prior import PositionPrior
    from .utility import auc, frame_target

    tables = []
    for col in range(held_in[0].labels.shape[1]):
        try:
            tables.append(PositionPrior.fit(held_in, bins=(grid[1], grid[0]), column=col))
        except ValueError:
            continue
    scores, targets = [], []
    for f in held_out:
        t, has = frame_target(f.labels)
        if not has.any():
            continue
        s = np.mean([p.score(np.asarray(f.points)[has], f.shape) for p in tables], axis=0)
        scores.append(s)
        targets.append(t)
    if not scores:
        return float("nan")
    return auc(np.concatenate(scores), np.concatenate(targets))


def split_labels(frames: Sequence[FrameLabels], held_out: float) -> Tuple[List[FrameLabels], List[FrameLabels]]:
    """(held-in, held-out) by frame index: the last ``held_out`` of the labelled frame indices
    (all detectors' labels of a frame fall on the same side)."""
    ids = sorted({int(f.frame) for f in frames})
    if len(ids) < 2:
        raise ValueError(f"{len(ids)} labelled frame(s): a held-out split needs at least 2")
    # at least one frame on each side
    cut = ids[min(max(int(round(len(ids) * (1.0 - float(held_out)))), 1), len(ids) - 1)]
    return [f for f in frames if f.frame < cut], [f for f in frames if f.frame >= cut]


def calibrate(footage: Any, out: PathLike, config: CalibrateConfig = CalibrateConfig(), *,
              base_weights: Optional[PathLike] = None,
              log: Callable[[str], None] = print,
              progress: Optional[Callable[[str, int, int], None]] = None) -> Dict[str, Any]:
    """Calibrate the utility head on ``footage`` and write weights to ``out``.

    Args:
        footage: :class:`pixer_cv.data.footage.Footage` (images and intrinsics only).
        out: the weight file (``.pt``) to write; ``<out>.calib/`` holds work in progress.
        config: :class:`CalibrateConfig`.
        base_weights: the P/U weights to keep (default: the shipped ones).
        log: one line per stage; progress: ``(stage, done, total)`` during labels / training.

    Returns:
        The model card (also in the weights' ``meta["utility_head"]`` and ``<out>.json``).

    Raises:
        FootageError: too short, too static, or too few labels; KeyboardInterrupt: after
        saving a checkpoint (start again to resume); its ``kept`` says in words what was kept
        (labels of how many frames, the training step, where).
    """
    from ..runtime.pixer import Pixer
    from ..runtime.weights import pretrained_path, read_weights, save_weights
    from .checkpoint import load_checkpoint, save_checkpoint, write_json
    from .utility import UtilityConfig, evaluate, prepare_frames, train_head

    t_start = time.time()
    out = Path(out)
    if out.suffix.lower() != ".pt":
        raise ValueError(f"--out must be a .pt weight file, got {out} (export it to ONNX afterwards)")
    work = out.with_name(out.name + ".calib")
    base = Path(base_weights) if base_weights is not None else pretrained_path("default")[0]
    log(f"footage: {footage.source} ({len(footage)} frames, intrinsics: {footage.intrinsics_from})")
    if getattr(footage, "truncated", False):
        log(f"note: only the first {len(footage)} frames of the video were read (choose others with --frames / --stride)")
    t0 = time.time()
    created = not work.exists()
    work.mkdir(parents=True, exist_ok=True)
    try:
        labelled, infos = build_labels(footage, config, work, progress)
        stats = label_stats(labelled)
        if stats["labelled"] < MIN_LABELLED:
            raise FootageError(f"only {stats['labelled']} keypoints got a verdict (at least {MIN_LABELLED} "
                               "needed): longer or more textured footage, or more detectors")
    except KeyboardInterrupt as exc:  # ``exc.kept``: what is kept (the CLI prints it in one line)
        exc.kept = getattr(exc, "kept", None) or f"nothing yet in {work}"  # type: ignore[attr-defined]
        raise
    except (FootageError, ValueError):
        if created and not any(work.iterdir()):
            work.rmdir()  # a refused run leaves nothing behind
        raise
    label_s = time.time() - t0
    for det, info in infos.items():
        log(f"labels {det}: offsets {info['offsets']} frames, {info['labelled']} of {info['keypoints']} "
            f"candidates labelled, positive rate {info['positive_rate']:.3f} ({info['geometry']})")
    # one held-out split (by labelled frame index) for the head, its AUC and the position table's
    in_labels, out_labels = split_labels(labelled, config.held_out)
    t0 = time.time()
    net = Pixer.load(base, backend="torch").net.eval()
    if getattr(net, "utility_head", None) is not None:
        net.utility_head = None  # a fresh head: this rig's labels only
    if config.labels.parallax:  # targets weighted by translational parallax (issue #35)
        from ..data.step_labels import frames_with_targets

        in_labels, out_labels = frames_with_targets(in_labels), frames_with_targets(out_labels)
    held_in = prepare_frames(net, footage, in_labels, footage.name)
    held_out = prepare_frames(net, footage, out_labels, footage.name)
    frames = held_in + held_out
    prep_s = time.time() - t0
    log(f"network features of {len(frames)} frames ({prep_s:.0f} s); training {len(held_in)}, "
        f"holding out {len(held_out)}")
    ucfg = UtilityConfig(steps=int(config.steps), grid_rows=int(config.grid[0]),
                         grid_cols=int(config.grid[1]), seed=int(config.seed))
    settings_key = _digest({"config": asdict(config), "content": footage.content_digest(), "base": str(base),
                            "labels": sorted(info["file"] for info in infos.values())})
    ckpt_path = work / f"train_{settings_key}.pt"
    resume = load_checkpoint(ckpt_path)["state"] if ckpt_path.is_file() else None
    if resume is not None:
        log(f"resuming training at step {resume['step']} ({ckpt_path})")
    saved: Dict[str, Any] = {}

    def checkpoint(state: Dict[str, Any]) -> None:
        save_checkpoint(ckpt_path, {"state": state})
        saved["step"] = state.get("step")

    try:
        record = train_head(net, held_in, ucfg,
                            progress=(lambda s, l: progress("train", s + 1, ucfg.steps)) if progress else None,
                            resume=resume, checkpoint=checkpoint,
                            max_seconds=60.0 * float(config.minutes), select_on=held_out)
    except KeyboardInterrupt as exc:
        step = saved.get("step", None if resume is None else resume.get("step"))
        exc.kept = (f"the labels in {work} and the training checkpoint at step {step} of {ucfg.steps} "  # type: ignore[attr-defined]
                    f"in {ckpt_path}" if step is not None else f"the labels in {work}")
        raise
    head = net.utility_head
    ev_in, ev_out = evaluate(head, held_in), evaluate(head, held_out)
    card = {
        "issue": 28, "kind": "calibrated", "arch": ucfg.arch(), "policy": CALIBRATED_POLICY,
        "backbone": f"frozen ({base.name}: P/U unchanged)",
        "footage": {"source": footage.source, "frames": len(footage),
                    "frame_range": [int(footage.frame_ids[0]), int(footage.frame_ids[-1]) + 1],
                    "intrinsics": footage.intrinsics_from},
        "label": "1 = the ratio-test (0.8) match to the frame `offset` later is an inlier of the "
                 "RANSAC two-view fit (1 px); mean over offsets; no poses read"
                 + ("; positives weighted by min(1, translational parallax / the frame's median)"
                    if config.labels.parallax else ""),
        "parallax_weighted": bool(config.labels.parallax),
        "detectors": list(infos), "pool": float(config.pool), "labels": infos,
        "labels_total": stats, "labels_wall_s": round(label_s, 1),
        "split": f"last {config.held_out:g} of the labelled frames (in time) held out",
        "steps": record["steps"], "steps_planned": int(config.steps), "minutes_cap": float(config.minutes),
        "stopped_early": record["stopped_early"], "selected_step": record["selected_step"],
        "selection": "the step with the best held-out label AUC (checked every 100 steps)",
        "selection_curve": record["selection_curve"], "batch_frames": ucfg.batch, "lr": ucfg.lr,
        "seed": int(config.seed), "train_wall_s": record["wall_s"], "prepare_wall_s": round(prep_s, 1),
        "pos_weight": record["pos_weight"], "last_loss": record["last_loss"],
        "loss_curve": record["loss_curve"][:: max(1, len(record["loss_curve"]) // 10)],
        "held_in": ev_in, "held_out": ev_out,
        "held_out_position_table_auc": round(_position_auc(in_labels, out_labels, config.grid), 4),
        "wall_s": round(time.time() - t_start, 1),
    }
    payload = read_weights(base)
    meta = {k: v for k, v in dict(payload.get("meta", {})).items() if k != "utility_head"}
    meta["utility_head"] = card
    save_weights(out, payload["preset"], net.state_dict(), meta)
    write_json(out.with_name(out.name + ".json"), card)
    if ckpt_path.is_file():
        ckpt_path.unlink()  # done: a later run with these settings starts fresh (labels stay cached)
    log(f"held-out label AUC {ev_out['auc']:.3f} (position table alone {card['held_out_position_table_auc']:.3f}); "
        f"wrote {out} ({card['wall_s']:.0f} s)")
    return card
