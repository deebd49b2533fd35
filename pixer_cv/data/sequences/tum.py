"""TUM RGB-D (``rgb.txt`` + ``groundtruth.txt``; Freiburg intrinsics when no ``calib.txt``)."""
from __future__ import annotations

import re  # noqa: F401
import warnings  # noqa: F401
from pathlib import Path
from typing import List, Optional  # noqa: F401

import numpy as np

from .base import (FORMATS, PathLike, Sequence, SequenceFormat, data_lines, floats, list_images,  # noqa: F401
                   pose_from_tq, read_intrinsics, read_kitti_poses, read_scalar_column,
                   require_file, timestamps_or_indices, associate_nearest, quaternion_to_rotation)


# Published TUM RGB-D intrinsics of the (uncalibrated, distorted) colour cameras.
TUM_CAMERAS = {
    "FR1": (517.3, 516.5, 318.6, 255.3),
    "FR2": (520.9, 521.0, 325.1, 249.7),
    "FR3": (535.4, 539.2, 320.1, 247.6),
}



def _detect_tum(path: Path) -> bool:
    return (path / "rgb.txt").is_file() and (path / "groundtruth.txt").is_file()


def _tum_intrinsics(path: Path, camera: Optional[str]) -> np.ndarray:
    calib = path / "calib.txt"
    if camera is None and calib.is_file():
        return read_intrinsics(calib)
    if camera is None:
        m = re.search(r"freiburg([123])", path.name.lower())
        if m:
            camera = f"fr{m.group(1)}"
            warnings.warn(
                f"{path}: no calib.txt; using TUM {camera} default intrinsics "
                "(inferred from the folder name; pass camera= / --camera to override)",
                stacklevel=3,
            )
        else:
            camera = "fr1"
            warnings.warn(
                f"{path}: no calib.txt and no camera given; defaulting to TUM fr1 intrinsics "
                f"{TUM_CAMERAS['FR1']} (pass camera='fr2'/'fr3' / --camera to override)",
                stacklevel=3,
            )
    key = camera.upper().replace("FREIBURG", "FR")
    if key not in TUM_CAMERAS:
        raise ValueError(f"unknown TUM camera {camera!r}; choose from fr1, fr2, fr3")
    fx, fy, cx, cy = TUM_CAMERAS[key]
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _load_tum(
    path: Path, camera: Optional[str] = None, max_dt: float = 0.02, **_: object
) -> Sequence:
    rgb_file = path / "rgb.txt"
    stamps, files = [], []
    for ln, text in data_lines(rgb_file):
        parts = text.split()
        if len(parts) < 2:
            raise ValueError(f"{rgb_file}:{ln}: expected 'timestamp filename', got {text!r}")
        stamps.append(floats(rgb_file, ln, parts[0], 1)[0])
        files.append(path / parts[1])
    if not files:
        raise ValueError(f"{rgb_file}: no image entries")
    gt_file = path / "groundtruth.txt"
    gt = np.asarray([floats(gt_file, ln, text, 8) for ln, text in data_lines(gt_file)])
    if len(gt) == 0:
        raise ValueError(f"{gt_file}: no poses")
    idx = associate_nearest(np.asarray(stamps), gt[:, 0], max_dt)
    keep = np.flatnonzero(idx >= 0)
    if len(keep) == 0:
        raise ValueError(
            f"{path}: no image in rgb.txt has a groundtruth.txt stamp within {max_dt} s"
        )
    poses = np.stack([pose_from_tq(gt[idx[i], 1:4], gt[idx[i], 4:8]) for i in keep])
    K = _tum_intrinsics(path, camera)
    seq = Sequence(
        path.name,
        [files[i] for i in keep],
        K,
        poses,
        np.asarray(stamps)[keep],
        "tum",
        meta={"dropped_unassociated": int(len(files) - len(keep))},
    )
    return seq


FORMATS.register(
    "tum", SequenceFormat(_detect_tum, _load_tum, "TUM RGB-D: rgb.txt + groundtruth.txt")
)


# --------------------------------------------------------------------------- EuRoC MAV
