"""Utility labels from real geometry (issue #22, item 1): for posed *training* sequences, which
detected keypoints make a ground-truth-correct match?

For every frame ``i`` and every minimum baseline ``b`` (one "offset" each), the partner frame is
the first ``j > i`` whose camera centre is at least ``b`` away (within ``max_gap`` frames, as
``pixer-cv match-quality`` picks pairs). Frame ``i``'s keypoints are matched to ``j``'s with the
ratio test (Lowe, 0.8, the VO's matcher) and each match is scored against the ground-truth
epipolar geometry (Sampson distance < ``threshold_px``, :func:`pixer_cv.eval.match_quality.sampson_px`).
So a label means exactly what the match-quality harness counts as a correct match.

Per keypoint and offset the label is ``1`` (its match is correct), ``0`` (it matched, wrongly,
or found no match that passes the ratio test while the pair exists) or ``-1`` (no partner frame
for that offset). Labels are cached on disk (``.npz`` per sequence × detector × settings) by
:func:`labels_cached`. Evaluation sequences are refused unless asked for explicitly.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

EVALUATION_SEQUENCES = ("kitti_00_first200", "vamr_checkerboard_desk")
"""Never labelled for training (the project evaluates on them)."""


@dataclass(frozen=True)
class LabelConfig:
    """How labels are made.

    Attributes:
        min_baselines: one offset per entry: the partner of frame i is the first frame at least
            this far (GT units, metres) from it.
        ratio: Lowe ratio of the matcher.
        threshold_px: Sampson distance below which a match is correct.
        max_gap: the partner is searched within this many frames.
        stride: label every ``stride``-th frame.
    """

    min_baselines: Tuple[float, ...] = (0.5, 1.5)
    ratio: float = 0.8
    threshold_px: float = 1.0
    max_gap: int = 30
    stride: int = 1

    def __post_init__(self) -> None:
        if not self.min_baselines or any(not float(b) > 0 for b in self.min_baselines):
            raise ValueError(f"min_baselines must be positive numbers, got {self.min_baselines}")
        if not 0 < float(self.ratio) <= 1 or not float(self.threshold_px) > 0:
            raise ValueError(f"ratio must be in (0, 1] and threshold_px > 0, got {self.ratio}, {self.threshold_px}")
        if int(self.max_gap) < 1 or int(self.stride) < 1:
            raise ValueError(f"max_gap and stride must be ≥ 1, got {self.max_gap}, {self.stride}")

    def key(self) -> str:
        """A short stable digest of the settings (cache file names)."""
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.blake2b(text.encode(), digest_size=6).hexdigest()


@dataclass
class FrameLabels:
    """One frame's keypoints and their labels.

    Attributes:
        frame: frame index in the sequence.
        points: (N, 2) float32 (x, y); responses / sizes: (N,) float32; octaves: (N,) int32.
        labels: (N, K) int8, one column per ``LabelConfig.min_baselines`` entry (1 / 0 / −1).
        partners: (K,) int32 partner frame per offset (−1 when none).
        shape: (H, W) of the image.
    """

    frame: int
    points: np.ndarray
    responses: np.ndarray
    sizes: np.ndarray
    octaves: np.ndarray
    labels: np.ndarray
    partners: np.ndarray
    shape: Tuple[int, int] = (0, 0)
    extra: Dict[str, Any] = field(default_factory=dict)


def _partner(centres: np.ndarray, i: int, min_baseline: float, max_gap: int) -> int:
    for j in range(i + 1, min(len(centres), i + max_gap + 1)):
        if np.linalg.norm(centres[j] - centres[i]) >= min_baseline:
            return j
    return -1


def label_sequence(sequence: Any, detector: Any, config: LabelConfig = LabelConfig(), *,
                   allow_evaluation: bool = False) -> List[FrameLabels]:
    """Detect with ``detector`` on every ``config.stride``-th frame and label its keypoints.

    Args:
        sequence: a :class:`pixer_cv.data.sequences.Sequence` (GT poses and ``K`` needed).
        detector: anything with ``detectAndCompute`` and ``defaultNorm`` (a cv2 Feature2D or a
            ``pixer_cv.create(...)`` detector — the bare one: labels are the detector's).
        config: :class:`LabelConfig`.
        allow_evaluation: label an evaluation sequence anyway (for measuring, never training).

    Returns:
        One :class:`FrameLabels` per labelled frame, in frame order.
    """
    from ..eval.match_quality import gt_fundamental, sampson_px
    from ..eval.matching import ratio_test_match

    if sequence.name in EVALUATION_SEQUENCES and not allow_evaluation:
        raise ValueError(f"{sequence.name} is an evaluation sequence: never label it for training "
                         "(pass allow_evaluation=True to measure on it)")
    matcher = cv2.BFMatcher(int(detector.defaultNorm()), crossCheck=False)
    centres = sequence.poses[:, :3, 3]
    cache: Dict[int, Tuple[Any, Optional[np.ndarray], Tuple[int, int]]] = {}

    def detect(k: int) -> Tuple[Any, Optional[np.ndarray], Tuple[int, int]]:
        if k not in cache:
            image = sequence.image(k)
            kps, des = detector.detectAndCompute(image, None)
            cache[k] = (list(kps) if kps is not None else [], des, tuple(image.shape[:2]))
        return cache[k]

    out: List[FrameLabels] = []
    for i in range(0, len(sequence) - 1, int(config.stride)):
        kps, des, shape = detect(i)
        n, k_off = len(kps), len(config.min_baselines)
        labels = np.full((n, k_off), -1, np.int8)
        partners = np.full(k_off, -1, np.int32)
        pts = (cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float32) if n
               else np.zeros((0, 2), np.float32))
        for c, b in enumerate(config.min_baselines):
            j = _partner(centres, i, float(b), int(config.max_gap))
            if j < 0:
                continue
            partners[c] = j
            labels[:, c] = 0
            kps_j, des_j, _ = detect(j)
            q, t = ratio_test_match(matcher, des, des_j, float(config.ratio))
            if not len(q):
                continue
            pts_j = cv2.KeyPoint_convert(kps_j).reshape(-1, 2).astype(np.float64)
            F = gt_fundamental(sequence.poses[i], sequence.poses[j], sequence.K)
            ok = sampson_px(F, pts[q].astype(np.float64), pts_j[t]) < float(config.threshold_px)
            labels[q, c] = ok.astype(np.int8)
        for stale in [k for k in cache if k < i]:  # frames a later pair can no longer reference
            del cache[stale]
        out.append(FrameLabels(
            frame=i, points=pts,
            responses=np.asarray([kp.response for kp in kps], np.float32),
            sizes=np.asarray([kp.size for kp in kps], np.float32),
            octaves=np.asarray([kp.octave for kp in kps], np.int32),
            labels=labels, partners=partners, shape=shape))
    return out


def save_labels(frames: Sequence[FrameLabels], path: Union[str, Path], meta: Dict[str, Any]) -> None:
    """Write labelled frames to one ``.npz`` (concatenated arrays + per-frame offsets)."""
    counts = np.asarray([len(f.points) for f in frames], np.int64)
    k = len(frames[0].partners) if frames else 0
    cat = lambda name, dt, shape: (np.concatenate([getattr(f, name) for f in frames])  # noqa: E731
                                   if frames else np.zeros(shape, dt))
    import io

    from ..eval.report import write_bytes_atomic

    buf = io.BytesIO()
    np.savez_compressed(
        buf, frame=np.asarray([f.frame for f in frames], np.int64), counts=counts,
        points=cat("points", np.float32, (0, 2)), responses=cat("responses", np.float32, (0,)),
        sizes=cat("sizes", np.float32, (0,)), octaves=cat("octaves", np.int32, (0,)),
        labels=cat("labels", np.int8, (0, k)),
        partners=np.asarray([f.partners for f in frames], np.int32).reshape(-1, k),
        shapes=np.asarray([f.shape for f in frames], np.int64).reshape(-1, 2),
        meta=np.asarray(json.dumps(meta)), **_extra_arrays(frames))
    # atomic, and a second Ctrl-C waits for it: a killed run never leaves a half-written cache
    write_bytes_atomic(path, buf.getvalue())


EXTRA_ARRAYS = ("parallax",)
"""Per-keypoint arrays in ``FrameLabels.extra`` that :func:`save_labels` keeps (when every frame has one)."""


def _extra_arrays(frames: Sequence[FrameLabels]) -> Dict[str, np.ndarray]:
    return {f"extra_{name}": np.concatenate([np.asarray(f.extra[name], np.float32) for f in frames])
            for name in EXTRA_ARRAYS if frames and all(name in f.extra for f in frames)}


def load_labels(path: Union[str, Path]) -> Tuple[List[FrameLabels], Dict[str, Any]]:
    """Read what :func:`save_labels` wrote → (frames, meta)."""
    with np.load(path, allow_pickle=False) as z:
        ends = np.cumsum(z["counts"])
        starts = ends - z["counts"]
        extras = {name: z[f"extra_{name}"] for name in EXTRA_ARRAYS if f"extra_{name}" in z.files}
        frames = [FrameLabels(int(fr), z["points"][a:b], z["responses"][a:b], z["sizes"][a:b],
                              z["octaves"][a:b], z["labels"][a:b], z["partners"][n],
                              tuple(int(v) for v in z["shapes"][n]),
                              {name: arr[a:b] for name, arr in extras.items()})
                  for n, (fr, a, b) in enumerate(zip(z["frame"], starts, ends))]
        return frames, json.loads(str(z["meta"]))


def labels_cached(seq_dir: Union[str, Path], detector_name: str, cache_dir: Union[str, Path],
                  config: LabelConfig = LabelConfig(), *, pool: float = 1.0,
                  **detector_kwargs: Any) -> List[FrameLabels]:
    """Labels of ``pixer_cv.create(detector_name)`` on the sequence at ``seq_dir``, computed once
    and cached as ``cache_dir/<sequence>__<detector>__<settings>.npz`` (the settings digest
    covers the label config, the over-detection ``pool`` and the detector's arguments).

    ``pool`` > 1 labels the over-detected candidates (:class:`pixer_cv.overdetect.OverDetector`):
    the keypoints a count-preserving policy chooses from, weak ones included."""
    from ..features import create
    from ..overdetect import OverDetector
    from .sequences import load_sequence

    seq = load_sequence(seq_dir)
    extra = {} if float(pool) == 1.0 else {"pool": float(pool)}
    settings = json.dumps({"config": asdict(config), "detector": detector_kwargs, **extra},
                          sort_keys=True)
    digest = hashlib.blake2b(settings.encode(), digest_size=6).hexdigest()
    path = Path(cache_dir) / f"{seq.name}__{detector_name.upper()}__{digest}.npz"
    if path.is_file():
        frames, _ = load_labels(path)
        return frames
    detector = create(detector_name, **detector_kwargs)
    if float(pool) != 1.0:
        detector = OverDetector(detector, float(pool))
    frames = label_sequence(seq, detector, config)
    save_labels(frames, path, {"sequence": seq.name, "detector": detector_name.upper(),
                               "settings": json.loads(settings)})
    return frames
