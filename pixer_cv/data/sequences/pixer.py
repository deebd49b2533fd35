"""This project's layout: ``images/``, ``poses.txt``, ``calib.txt``, ``timestamps.txt``."""
from __future__ import annotations

import re  # noqa: F401
import warnings  # noqa: F401
from pathlib import Path
from typing import List, Optional  # noqa: F401

import numpy as np  # noqa: F401

from .base import (FORMATS, PathLike, Sequence, SequenceFormat, data_lines, floats, list_images,  # noqa: F401
                   pose_from_tq, read_intrinsics, read_kitti_poses, read_scalar_column,
                   require_file, timestamps_or_indices, associate_nearest, quaternion_to_rotation)


def _detect_pixer(path: Path) -> bool:
    return (path / "images").is_dir() and (path / "poses.txt").is_file()


def _load_pixer(path: Path, **_: object) -> Sequence:
    images = list_images(path / "images")
    poses = read_kitti_poses(path / "poses.txt")
    if len(poses) != len(images):
        raise ValueError(
            f"{path / 'poses.txt'}: {len(poses)} poses but {len(images)} images in "
            f"{path / 'images'}"
        )
    K = read_intrinsics(path / "calib.txt")
    stamps = timestamps_or_indices(path / "timestamps.txt", len(images), 1.0)
    return Sequence(path.name, images, K, poses, stamps, "pixer")


FORMATS.register(
    "pixer",
    SequenceFormat(_detect_pixer, _load_pixer, "images/ + poses.txt + calib.txt [+ timestamps.txt]"),
)


# --------------------------------------------------------------------------- KITTI odometry
