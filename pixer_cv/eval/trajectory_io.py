"""Trajectory files the field's tools read (issue #37): KITTI (12 numbers a line: the first three
rows of the camera-to-world matrix, row-major) and TUM (``timestamp tx ty tz qx qy qz qw``).

``pixer-cv vo / table / demo --save-trajectories DIR`` write, per sequence, the ground truth
``DIR/<sequence>/gt.kitti`` (and ``gt.tum``) and every run as
``DIR/<sequence>/<detector>_<variant>_seed<k>.kitti`` (and ``.tum``), so that

    evo_ape kitti DIR/<sequence>/gt.kitti DIR/<sequence>/ORB_pixer_seed0.kitti -a

reproduces the ATE RMSE pixer_cv reports (SE(3) Umeyama alignment, no scale: the VO takes each
step's length from the ground truth), and ``evo_rpe kitti … -r angle_deg`` (mean) its RPE
rotation (``docs/evaluation.md``).
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, Union

import numpy as np

from .report import write_text_atomic

PathLike = Union[str, Path]


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """(4,) float64 unit quaternion (qx, qy, qz, qw), qw ≥ 0, of a (3, 3) rotation matrix
    (Shepperd's method: the largest of the four squared components is taken first)."""
    R = np.asarray(R, np.float64).reshape(3, 3)
    tr = float(np.trace(R))
    diag = (tr, R[0, 0], R[1, 1], R[2, 2])
    k = int(np.argmax(diag))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4.0]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [s / 4.0, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, s / 4.0, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4.0, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q, np.float64)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def _poses(poses: np.ndarray) -> np.ndarray:
    p = np.asarray(poses, np.float64)
    if p.ndim != 3 or p.shape[1:] not in ((4, 4), (3, 4)):
        raise ValueError(f"poses must be (N, 4, 4) or (N, 3, 4), got {p.shape}")
    return p


def kitti_text(poses: np.ndarray) -> str:
    """(N, 4, 4) or (N, 3, 4) camera-to-world poses as KITTI lines (17 significant digits:
    parsing them gives the same float64 values back)."""
    p = _poses(poses)
    rows = p[:, :3, :4].reshape(len(p), 12)
    return "".join(" ".join(f"{v:.17g}" for v in r) + "\n" for r in rows)


def write_kitti(path: PathLike, poses: np.ndarray) -> Path:
    """Write (N, 4, 4) camera-to-world poses in the KITTI format (:func:`kitti_text`)."""
    return write_text_atomic(Path(path), kitti_text(poses))


def tum_text(timestamps: np.ndarray, poses: np.ndarray) -> str:
    """Poses with their (N,) timestamps (seconds) as TUM lines (17 significant digits)."""
    p = _poses(poses)
    ts = np.asarray(timestamps, np.float64).reshape(-1)
    if len(ts) != len(p):
        raise ValueError(f"{len(ts)} timestamps for {len(p)} poses")
    if np.any(np.diff(ts) <= 0):
        raise ValueError("TUM timestamps must increase strictly")
    lines = []
    for t, T in zip(ts, p):
        q = rotation_to_quaternion(T[:3, :3])
        vals = [t, *T[:3, 3], *q]
        lines.append(" ".join(f"{v:.17g}" for v in vals) + "\n")
    return "".join(lines)


def write_tum(path: PathLike, timestamps: np.ndarray, poses: np.ndarray) -> Path:
    """Write poses with their (N,) timestamps (seconds) in the TUM format (:func:`tum_text`)."""
    return write_text_atomic(Path(path), tum_text(timestamps, poses))


def run_name(detector: str, variant: str, seed: int) -> str:
    """``<detector>_<variant>_seed<k>`` with anything but letters, digits, ``-`` and ``.`` as ``-``."""
    clean = lambda s: re.sub(r"[^A-Za-z0-9.\-]+", "-", str(s)).strip("-") or "x"  # noqa: E731
    return f"{clean(detector)}_{clean(variant)}_seed{int(seed)}"


def save_run(directory: PathLike, sequence: str, timestamps: np.ndarray, gt: np.ndarray,
             poses: np.ndarray, name: str) -> Dict[str, Path]:
    """Write the ground truth and one run's trajectory, in both formats, under
    ``directory/<sequence>/``; returns the run's paths by format. A ground-truth file already
    there is kept only when it holds exactly this ground truth (another cut of the sequence
    rewrites it: evo must never compare against stale poses)."""
    root = Path(directory) / re.sub(r"[^A-Za-z0-9.\-_]+", "-", str(sequence))
    ts = np.asarray(timestamps, np.float64)
    if len(ts) < 2 or np.any(np.diff(ts) <= 0):  # frame indices where a source has no times
        ts = np.arange(len(gt), dtype=np.float64)
    for path, text in ((root / "gt.kitti", kitti_text(gt)), (root / "gt.tum", tum_text(ts, gt))):
        if not path.is_file() or path.read_text() != text:
            write_text_atomic(path, text)
    return {"kitti": write_kitti(root / f"{name}.kitti", poses),
            "tum": write_tum(root / f"{name}.tum", ts, poses)}
