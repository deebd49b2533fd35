"""KITTI odometry as distributed (``sequences/NN/image_0``, ``poses/NN.txt``)."""
from __future__ import annotations

import re  # noqa: F401
import warnings  # noqa: F401
from pathlib import Path
from typing import List, Optional  # noqa: F401

import numpy as np

from .base import (FORMATS, PathLike, Sequence, SequenceFormat, data_lines, floats, list_images,  # noqa: F401
                   pose_from_tq, read_intrinsics, read_kitti_poses, read_scalar_column,
                   require_file, timestamps_or_indices, associate_nearest, quaternion_to_rotation)


def _is_kitti_seq_dir(path: Path) -> bool:
    return (path / "image_0").is_dir() and (path / "calib.txt").is_file()


def _detect_kitti(path: Path) -> bool:
    if _is_kitti_seq_dir(path):
        return True
    seqs = path / "sequences"
    return seqs.is_dir() and any(_is_kitti_seq_dir(p) for p in seqs.iterdir() if p.is_dir())


def read_kitti_p0(path: PathLike) -> np.ndarray:
    """K (3, 3) float64 from the ``P0:`` line of a KITTI odometry ``calib.txt``."""
    path = Path(path)
    for ln, text in data_lines(path):
        if text.startswith("P0:"):
            P = np.asarray(floats(path, ln, text[3:], 12), dtype=np.float64).reshape(3, 4)
            return P[:, :3].copy()
    raise ValueError(f"{path}: no 'P0:' line (expected 'P0: 12 numbers of the 3x4 projection')")


def _load_kitti(path: Path, sequence: Optional[str] = None, **_: object) -> Sequence:
    if _is_kitti_seq_dir(path):
        seq_dir = path
        seq_id = path.name
        root = path.parent.parent
    else:
        available = sorted(p.name for p in (path / "sequences").iterdir() if _is_kitti_seq_dir(p))
        if sequence is None:
            if len(available) != 1:
                raise ValueError(
                    f"{path} is a KITTI odometry root with sequences {available}; "
                    "pass sequence='NN' (CLI: --sequence NN) or the path sequences/NN"
                )
            sequence = available[0]
        seq_id = str(sequence)
        if seq_id.isdigit():
            seq_id = f"{int(seq_id):02d}"
        seq_dir = path / "sequences" / seq_id
        if not _is_kitti_seq_dir(seq_dir):
            raise FileNotFoundError(
                f"KITTI sequence {seq_id!r} not found under {path / 'sequences'}; "
                f"available: {available}"
            )
        root = path
    images = list_images(seq_dir / "image_0")
    K = read_kitti_p0(seq_dir / "calib.txt")
    pose_file = root / "poses" / f"{seq_id}.txt"
    if not pose_file.is_file():
        raise FileNotFoundError(
            f"ground-truth poses not found: {pose_file} (KITTI provides poses for 00-10 only)"
        )
    poses = read_kitti_poses(pose_file)
    if len(poses) != len(images):
        raise ValueError(f"{pose_file}: {len(poses)} poses but {len(images)} images in {seq_dir / 'image_0'}")
    stamps = timestamps_or_indices(seq_dir / "times.txt", len(images), 0.1)
    return Sequence(f"kitti_{seq_id}", images, K, poses, stamps, "kitti")


FORMATS.register(
    "kitti",
    SequenceFormat(_detect_kitti, _load_kitti, "KITTI odometry: sequences/NN/image_0 + poses/NN.txt"),
)


# --------------------------------------------------------------------------- TUM RGB-D
