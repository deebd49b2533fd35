"""EuRoC MAV, ASL layout (``mav0/cam0``, ``state_groundtruth_estimate0``)."""
from __future__ import annotations

import re  # noqa: F401
import warnings  # noqa: F401
from pathlib import Path
from typing import List, Optional  # noqa: F401

import numpy as np

from .base import (FORMATS, PathLike, Sequence, SequenceFormat, data_lines, floats, list_images,  # noqa: F401
                   pose_from_tq, read_intrinsics, read_kitti_poses, read_scalar_column,
                   require_file, timestamps_or_indices, associate_nearest, quaternion_to_rotation)


def _euroc_mav0(path: Path) -> Path:
    return path / "mav0" if (path / "mav0").is_dir() else path


def _detect_euroc(path: Path) -> bool:
    return (_euroc_mav0(path) / "cam0" / "data.csv").is_file()


def _yaml_numbers(path: Path, key: str) -> List[float]:
    """Numbers of ``key: [..]`` or ``key: {.., data: [..]}`` in a flat EuRoC sensor.yaml."""
    text = require_file(path).read_text(encoding="utf-8")
    m = re.search(rf"^\s*{re.escape(key)}\s*:", text, flags=re.MULTILINE)
    if m is None:
        raise ValueError(f"{path}: no '{key}:' entry")
    rest = text[m.end():]
    start = rest.find("[")
    next_key = re.search(r"^\S[^:\n]*:", rest, flags=re.MULTILINE)
    if start < 0 or (next_key is not None and next_key.start() < start):
        raise ValueError(f"{path}: '{key}:' has no [..] list")
    end = rest.find("]", start)
    if end < 0:
        raise ValueError(f"{path}: unterminated list for '{key}:'")
    body = rest[start + 1:end]
    try:
        return [float(v) for v in body.replace("\n", " ").split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{path}: non-numeric value in '{key}:' list") from None


def _load_euroc(path: Path, max_dt: float = 0.02, **_: object) -> Sequence:
    mav0 = _euroc_mav0(path)
    cam_csv = mav0 / "cam0" / "data.csv"
    stamps_ns, files = [], []
    for ln, text in data_lines(cam_csv):
        parts = [p.strip() for p in text.split(",")]
        if len(parts) < 2:
            raise ValueError(f"{cam_csv}:{ln}: expected 'timestamp [ns],filename', got {text!r}")
        try:
            stamps_ns.append(int(parts[0]))
        except ValueError:
            raise ValueError(f"{cam_csv}:{ln}: bad timestamp {parts[0]!r}") from None
        files.append(mav0 / "cam0" / "data" / parts[1])
    if not files:
        raise ValueError(f"{cam_csv}: no image entries")
    yaml = mav0 / "cam0" / "sensor.yaml"
    t_bs = _yaml_numbers(yaml, "T_BS")
    if len(t_bs) != 16:
        raise ValueError(f"{yaml}: T_BS must have 16 numbers, got {len(t_bs)}")
    T_BS = np.asarray(t_bs, dtype=np.float64).reshape(4, 4)
    intr = _yaml_numbers(yaml, "intrinsics")
    if len(intr) != 4:
        raise ValueError(f"{yaml}: intrinsics must be [fu, fv, cu, cv], got {intr}")
    fx, fy, cx, cy = intr
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    gt_csv = mav0 / "state_groundtruth_estimate0" / "data.csv"
    rows = []
    for ln, text in data_lines(gt_csv):
        values = floats(gt_csv, ln, text, None, sep=",")
        if len(values) < 8:
            raise ValueError(f"{gt_csv}:{ln}: expected at least 8 columns (t, p xyz, q wxyz)")
        rows.append(values[:8])
    if not rows:
        raise ValueError(f"{gt_csv}: no poses")
    gt = np.asarray(rows, dtype=np.float64)
    img_t = np.asarray(stamps_ns, dtype=np.float64) * 1e-9
    idx = associate_nearest(img_t, gt[:, 0] * 1e-9, max_dt)
    keep = np.flatnonzero(idx >= 0)
    if len(keep) == 0:
        raise ValueError(f"{path}: no cam0 image has a ground-truth stamp within {max_dt} s")
    poses = []
    for i in keep:
        r = gt[idx[i]]
        T_WB = pose_from_tq(r[1:4], (r[5], r[6], r[7], r[4]))  # EuRoC stores q as w x y z
        poses.append(T_WB @ T_BS)
    name = path.name if path.name != "mav0" else path.parent.name
    return Sequence(
        name,
        [files[i] for i in keep],
        K,
        np.stack(poses),
        img_t[keep],
        "euroc",
        meta={"dropped_unassociated": int(len(files) - len(keep))},
    )


FORMATS.register(
    "euroc",
    SequenceFormat(_detect_euroc, _load_euroc, "EuRoC MAV: mav0/cam0 + state_groundtruth_estimate0"),
)


# --------------------------------------------------------------------------- public entry points
