"""Image sequences with ground-truth camera poses for monocular VO evaluation.

Four on-disk formats are understood, each registered in :data:`FORMATS` as a
``(detect, load)`` pair; :func:`load_sequence` asks every registered format whether it
recognises a path and loads with the one that does:

``pixer``
    This project's layout: ``images/NNNNNN.png|jpg``, ``poses.txt`` (KITTI-style 3x4
    row-major camera-to-world, one line per image), ``calib.txt`` (``fx fy cx cy``) and an
    optional ``timestamps.txt`` (one float per image; frame indices when absent).
``kitti``
    KITTI odometry as distributed: ``sequences/NN/image_0/*.png``, ``sequences/NN/calib.txt``
    (``P0:`` line), ``sequences/NN/times.txt`` and ``poses/NN.txt``. The path may be the
    dataset root (then pass ``sequence="NN"``) or ``sequences/NN``.
``tum``
    TUM RGB-D: ``rgb.txt`` + ``groundtruth.txt`` (``t tx ty tz qx qy qz qw``); each image is
    associated with the nearest ground-truth stamp within ``max_dt`` (0.02 s), images
    without one are dropped. Intrinsics come from ``calib.txt`` (``fx fy cx cy``) when
    present, else from the published Freiburg defaults chosen by ``camera`` (``fr1``,
    ``fr2``, ``fr3``); with neither, ``fr1`` is used and a warning says so. The Freiburg 1/2
    images are distorted; no undistortion is done.
``euroc``
    EuRoC MAV (ASL layout): ``mav0/cam0/data.csv``, ``mav0/cam0/sensor.yaml`` (``T_BS`` and
    ``intrinsics``) and ``mav0/state_groundtruth_estimate0/data.csv``. The cam0 pose is
    ``T_WB · T_BS``, associated by nearest stamp within ``max_dt``. EuRoC images are
    distorted (radial-tangential); no undistortion is done, so VO accuracy on EuRoC is
    limited by the lens model — undistort beforehand if that matters.

Images are read lazily, one at a time, as 8-bit greyscale.

Layout of this package: :mod:`.base` (the :class:`Sequence` record, the registry, the shared
readers) and one loader module per format (:mod:`.pixer`, :mod:`.kitti`, :mod:`.tum`,
:mod:`.euroc`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from . import euroc, kitti, pixer, tum  # noqa: F401  (register the formats)
from ..images import IMAGE_SUFFIXES  # noqa: F401
from .base import (FORMATS, PathLike, Sequence, SequenceFormat, associate_nearest,  # noqa: F401
                   quaternion_to_rotation, read_intrinsics, read_kitti_poses)
from .kitti import read_kitti_p0  # noqa: F401
from .tum import TUM_CAMERAS  # noqa: F401


def detect_format(path: PathLike) -> str:
    """Name of the registered format that recognises ``path``.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: no format (or more than one) recognises it.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"sequence path not found: {path}")
    if not path.is_dir():
        raise ValueError(f"sequence path must be a directory: {path}")
    matches = [name for name in FORMATS if FORMATS.get(name).detect(path)]
    if not matches:
        formats = "; ".join(f"{n.lower()}: {FORMATS.get(n).description}" for n in FORMATS)
        raise ValueError(f"{path}: not a recognised sequence layout ({formats})")
    if len(matches) > 1:
        raise ValueError(f"{path}: ambiguous layout, matches {matches}; pass fmt=")
    return matches[0].lower()


def load_sequence(
    path: PathLike,
    max_frames: Optional[int] = None,
    *,
    fmt: Optional[str] = None,
    sequence: Optional[str] = None,
    camera: Optional[str] = None,
    max_dt: float = 0.02,
) -> Sequence:
    """Load a sequence, auto-detecting its format (see module docstring).

    Args:
        path: sequence folder (or KITTI root with ``sequence``), or ``"sample"`` for the
            bundled KITTI 00 sample.
        max_frames: keep only the first ``max_frames`` frames.
        fmt: force a format name (``pixer``, ``kitti``, ``tum``, ``euroc``).
        sequence: KITTI sequence id when ``path`` is the dataset root.
        camera: TUM camera (``fr1``/``fr2``/``fr3``) when there is no ``calib.txt``.
        max_dt: timestamp association tolerance in seconds (TUM, EuRoC).

    Returns:
        The :class:`Sequence`.
    """
    if isinstance(path, str) and path == "sample":
        path = sample_path()
    path = Path(path)
    name = fmt.lower() if fmt else detect_format(path)
    if fmt and not path.exists():
        raise FileNotFoundError(f"sequence path not found: {path}")
    seq = FORMATS.get(name).load(path, sequence=sequence, camera=camera, max_dt=max_dt)
    return seq.head(max_frames)


def sample_path() -> Path:
    """Path of the bundled sample sequence (first frames of KITTI odometry 00)."""
    from importlib.resources import files

    try:
        candidate = Path(str(files("pixer_cv.samples"))) / "kitti00_sample"
        if candidate.is_dir():
            return candidate
    except (ModuleNotFoundError, TypeError):
        pass
    candidate = Path(__file__).resolve().parent.parent / "samples" / "kitti00_sample"
    if not candidate.is_dir():
        raise FileNotFoundError(f"bundled sample not found: {candidate}")
    return candidate
