"""Utility labels at the client's step, weighted by translational parallax (issue #34 item 3).

What fails in a frame-to-frame VO is the translation direction (:mod:`pixer_cv.eval.pose_stats`).
A keypoint helps it when it (a) makes a ground-truth-correct match to the frame the client
pairs it with — ``step`` frames later, the step the VO front-ends use — and (b) moves with the
translation, not only with the rotation: a point at infinity satisfies the epipolar constraint
for any translation and constrains none.

For frame i and its partner j = i + step (posed *training* sequences only), the candidates
are matched with the ratio test (0.8) and a match is correct when its Sampson distance to the
ground-truth F is below 1 px (as :mod:`pixer_cv.data.utility_labels`). Its **translational
parallax** is ``|x_j − π(K R_ji K⁻¹ x̃_i)|``: how far it lies from where the infinite homography
(rotation only) would put it. The training target of a keypoint is

    correct · min(1, parallax / median parallax of the frame's correct matches)

so correct near points count fully, correct distant ones in proportion to what they tell
about the translation, wrong or unmatched ones 0 (the median normalises scenes of different
motion). Declared before any candidate was measured.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, List, Sequence, Union

import cv2
import numpy as np

from .utility_labels import EVALUATION_SEQUENCES, FrameLabels, load_labels, save_labels


def translational_parallax(x_i: np.ndarray, x_j: np.ndarray, K: np.ndarray, R_ji: np.ndarray) -> np.ndarray:
    """(N,) float64 pixels between each ``x_j`` and frame i's point ``x_i`` moved by the
    infinite homography ``K R_ji K⁻¹`` (``X_j = R_ji X_i + t_ji``).

    Args:
        x_i, x_j: (N, 2) matched pixel points in frames i and j; K: (3, 3); R_ji: (3, 3).
    """
    K = np.asarray(K, np.float64)
    H = K @ np.asarray(R_ji, np.float64) @ np.linalg.inv(K)
    xi = np.c_[np.asarray(x_i, np.float64).reshape(-1, 2), np.ones(len(x_i))]
    w = xi @ H.T
    moved = w[:, :2] / w[:, 2:3]
    return np.linalg.norm(np.asarray(x_j, np.float64).reshape(-1, 2) - moved, axis=1)


def parallax_target(labels: np.ndarray, parallax: np.ndarray) -> np.ndarray:
    """(N,) float32 targets from (N,) labels (1 correct / 0 wrong or unmatched / −1 no partner)
    and (N,) parallax: ``correct · min(1, parallax / median(parallax of the correct))``; −1 where
    the label is −1. A frame with no correct match (or zero median parallax) gets the labels."""
    lab = np.asarray(labels, np.float64).reshape(-1)
    par = np.asarray(parallax, np.float64).reshape(-1)
    ok = lab > 0
    out = np.where(lab < 0, -1.0, 0.0)
    if ok.any():
        ref = float(np.median(par[ok]))
        out[ok] = np.minimum(1.0, par[ok] / ref) if ref > 0 else 1.0
    return out.astype(np.float32)


def label_steps(sequence: Any, detector: Any, step: int, *, ratio: float = 0.8, threshold_px: float = 1.0,
                stride: int = 1, allow_evaluation: bool = False) -> List[FrameLabels]:
    """Label every ``stride``-th frame's keypoints against the frame ``step`` later.

    Returns:
        :class:`FrameLabels` with ``labels`` (N, 1) int8 and ``extra["parallax"]`` (N,) float32
        (0 where not correct), one per labelled frame ``0, stride, 2·stride, … < len − step``:
        the last ``step`` frames have no partner and get no entry (never −1 labels).
    """
    from ..eval.match_quality import gt_fundamental, sampson_px
    from ..eval.matching import ratio_test_match

    if sequence.name in EVALUATION_SEQUENCES and not allow_evaluation:
        raise ValueError(f"{sequence.name} is an evaluation sequence: never label it for training")
    if int(step) < 1 or int(stride) < 1:
        raise ValueError(f"step and stride must be >= 1, got {step}, {stride}")
    matcher = cv2.BFMatcher(int(detector.defaultNorm()), crossCheck=False)
    cache: dict = {}

    def detect(k: int):
        if k not in cache:
            image = sequence.image(k)
            kps, des = detector.detectAndCompute(image, None)
            kps = list(kps) if kps is not None else []
            pts = cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float64) if kps else np.zeros((0, 2))
            cache[k] = (kps, pts, des, tuple(image.shape[:2]))
        return cache[k]

    out: List[FrameLabels] = []
    for i in range(0, len(sequence) - int(step), int(stride)):
        j = i + int(step)
        kps, pts, des, shape = detect(i)
        n = len(kps)
        labels = np.zeros((n, 1), np.int8)
        parallax = np.zeros(n, np.float32)
        _, pts_j, des_j, _ = detect(j)
        q, t = ratio_test_match(matcher, des, des_j, float(ratio))
        if len(q):
            F = gt_fundamental(sequence.poses[i], sequence.poses[j], sequence.K)
            ok = sampson_px(F, pts[q], pts_j[t]) < float(threshold_px)
            labels[q, 0] = ok.astype(np.int8)
            T_ji = np.linalg.inv(sequence.poses[j]) @ sequence.poses[i]
            par = translational_parallax(pts[q], pts_j[t], sequence.K, T_ji[:3, :3])
            parallax[q[ok]] = par[ok]
        for stale in [k for k in cache if k < i]:
            del cache[stale]
        out.append(FrameLabels(
            frame=i, points=pts.astype(np.float32),
            responses=np.asarray([kp.response for kp in kps], np.float32),
            sizes=np.asarray([kp.size for kp in kps], np.float32),
            octaves=np.asarray([kp.octave for kp in kps], np.int32),
            labels=labels, partners=np.asarray([j], np.int32), shape=shape,
            extra={"parallax": parallax}))
    return out


def step_labels_cached(seq_dir: Union[str, Path], detector_name: str, cache_dir: Union[str, Path], step: int,
                       *, stride: int = 1, pool: float = 1.5) -> List[FrameLabels]:
    """:func:`label_steps` of ``pixer_cv.create(detector_name)`` over-detecting by ``pool``
    (the candidates a count-preserving policy chooses from), cached as
    ``cache_dir/<sequence>__<detector>__step<S>_stride<N>_pool<P>.npz``."""
    from ..features import create
    from ..overdetect import OverDetector
    from .sequences import load_sequence

    seq = load_sequence(seq_dir)
    path = Path(cache_dir) / f"{seq.name}__{detector_name.upper()}__step{step}_stride{stride}_pool{pool:g}.npz"
    if path.is_file():
        frames, _ = load_labels(path)
        return frames
    detector: Any = create(detector_name)
    if float(pool) != 1.0:
        detector = OverDetector(detector, float(pool))
    frames = label_steps(seq, detector, step, stride=stride)
    save_labels(frames, path, {"sequence": seq.name, "detector": detector_name.upper(), "step": step,
                               "stride": stride, "pool": pool})
    return frames


def frames_with_targets(frames: Sequence[FrameLabels]) -> List[FrameLabels]:
    """Copies with ``extra["target"]``: the :func:`parallax_target` in [0, 1] (the mean over the
    label columns that have a verdict; −1 where none has), which
    :func:`pixer_cv.training.utility.prepare_frames` trains on."""
    out = []
    for f in frames:
        lab = np.asarray(f.labels).reshape(len(f.points), -1)
        par = np.asarray(f.extra.get("parallax", np.zeros(lab.shape, np.float32))).reshape(lab.shape)
        cols = np.stack([parallax_target(lab[:, c], par[:, c]) for c in range(lab.shape[1])], axis=1)
        valid = cols >= 0
        t = np.where(valid.any(axis=1), np.where(valid, cols, 0).sum(axis=1) / np.maximum(valid.sum(axis=1), 1),
                     -1.0).astype(np.float32)
        out.append(FrameLabels(f.frame, f.points, f.responses, f.sizes, f.octaves, f.labels, f.partners,
                               f.shape, {**f.extra, "target": t}))
    return out

