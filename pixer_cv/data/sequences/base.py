"""The :class:`Sequence` record, the format registry and the text/pose readers the format
loaders share (one loader per format in the sibling modules)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Union

import numpy as np

from ...registry import Registry
from ..images import IMAGE_SUFFIXES

PathLike = Union[str, Path]


@dataclass
class Sequence:
    """A monocular image sequence with ground truth.

    Attributes:
        name: human-readable sequence name.
        image_paths: one path per frame, in temporal order.
        K: (3, 3) float64 camera intrinsics.
        poses: (N, 4, 4) float64 ground-truth camera-to-world poses.
        timestamps: (N,) float64 seconds (or frame indices where the source has none).
        source_format: name of the format it was loaded from.
    """

    name: str
    image_paths: List[Path]
    K: np.ndarray
    poses: np.ndarray
    timestamps: np.ndarray
    source_format: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.image_paths = [Path(p) for p in self.image_paths]
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.poses = np.asarray(self.poses, dtype=np.float64).reshape(-1, 4, 4)
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64).reshape(-1)
        n = len(self.image_paths)
        if len(self.poses) != n or len(self.timestamps) != n:
            raise ValueError(
                f"sequence {self.name!r}: {n} images but {len(self.poses)} poses and "
                f"{len(self.timestamps)} timestamps"
            )

    def __len__(self) -> int:
        return len(self.image_paths)

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` as an (H, W) uint8 greyscale array (read from disk on each call)."""
        import cv2

        path = self.image_paths[i]
        if not path.is_file():
            raise FileNotFoundError(f"image not found: {path}")
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"could not decode image: {path}")
        if img.dtype != np.uint8:  # 16-bit sources
            img = (img / 257).astype(np.uint8)
        return img

    @property
    def centres(self) -> np.ndarray:
        """(N, 3) float64 ground-truth camera centres in the world frame."""
        return self.poses[:, :3, 3].copy()

    def skip(self, first: int) -> "Sequence":
        """The sequence without its first ``first`` frames (the sequence itself when 0)."""
        first = int(first)
        if first == 0:
            return self
        if not 0 < first < len(self):
            raise ValueError(f"cannot skip {first} of {len(self)} frames")
        return Sequence(
            name=self.name,
            image_paths=self.image_paths[first:],
            K=self.K,
            poses=self.poses[first:],
            timestamps=self.timestamps[first:],
            source_format=self.source_format,
            meta=dict(self.meta),
        )

    def every(self, step: int) -> "Sequence":
        """Every ``step``-th frame (0, step, 2·step, …); the sequence itself when ``step`` is 1.

        A frame step is the keyframe rule of the indoor rows: at 30 Hz hand-held, consecutive
        frames move millimetres, too little parallax for a stable essential matrix.
        """
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or int(step) < 1:
            raise ValueError(f"frame step must be an integer ≥ 1, got {step!r}")
        step = int(step)
        if step == 1:
            return self
        meta = dict(self.meta)
        meta["frame_step"] = step * int(self.meta.get("frame_step", 1))
        return Sequence(
            name=self.name,
            image_paths=self.image_paths[::step],
            K=self.K,
            poses=self.poses[::step],
            timestamps=self.timestamps[::step],
            source_format=self.source_format,
            meta=meta,
        )

    def head(self, max_frames: Optional[int]) -> "Sequence":
        """The first ``max_frames`` frames (the sequence itself when None or not shorter)."""
        if max_frames is None or max_frames >= len(self):
            return self
        if max_frames < 1:
            raise ValueError(f"max_frames must be >= 1, got {max_frames}")
        return Sequence(
            name=self.name,
            image_paths=self.image_paths[:max_frames],
            K=self.K,
            poses=self.poses[:max_frames],
            timestamps=self.timestamps[:max_frames],
            source_format=self.source_format,
            meta=dict(self.meta),
        )


class SequenceFormat(NamedTuple):
    """A registered on-disk format: ``detect(path) -> bool`` and ``load(path, **options)``."""

    detect: Callable[[Path], bool]
    load: Callable[..., Sequence]
    description: str


FORMATS: Registry[SequenceFormat] = Registry("sequence format")


# --------------------------------------------------------------------------- parsing helpers
def require_file(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"required file not found: {path}")
    return path


def data_lines(path: Path, comment: str = "#") -> List[tuple]:
    """(line number, stripped text) of non-empty, non-comment lines."""
    out = []
    with open(require_file(path), "r", encoding="utf-8") as fh:
        for lineno, raw in enumerate(fh, 1):
            text = raw.strip()
            if text and not text.startswith(comment):
                out.append((lineno, text))
    return out


def floats(path: Path, lineno: int, text: str, n: Optional[int], sep: Optional[str] = None):
    parts = [p for p in (text.split(sep) if sep else text.split()) if p.strip() != ""]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{path}:{lineno}: expected numbers, got {text!r}") from None
    if n is not None and len(values) != n:
        raise ValueError(f"{path}:{lineno}: expected {n} numbers, got {len(values)}: {text!r}")
    return values


def read_kitti_poses(path: PathLike) -> np.ndarray:
    """Read KITTI-style poses: one 3x4 row-major matrix (12 numbers) per line.

    Returns:
        (N, 4, 4) float64 homogeneous matrices.
    """
    path = Path(path)
    rows = [floats(path, ln, text, 12) for ln, text in data_lines(path)]
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    if rows:
        poses[:, :3, :4] = np.asarray(rows, dtype=np.float64).reshape(-1, 3, 4)
    return poses


def read_intrinsics(path: PathLike) -> np.ndarray:
    """Read ``calib.txt``: ``fx fy cx cy`` (or 9 numbers of a row-major K) on the first line.

    Returns:
        (3, 3) float64 K.
    """
    path = Path(path)
    lines = data_lines(path)
    if not lines:
        raise ValueError(f"{path}: empty calibration file, expected 'fx fy cx cy'")
    ln, text = lines[0]
    values = floats(path, ln, text, None)
    if len(values) == 4:
        fx, fy, cx, cy = values
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    elif len(values) == 9:
        K = np.asarray(values, dtype=np.float64).reshape(3, 3)
    else:
        raise ValueError(
            f"{path}:{ln}: expected 'fx fy cx cy' (4 numbers) or a 3x3 K (9), got {text!r}"
        )
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"{path}:{ln}: focal lengths must be positive, got {text!r}")
    return K


def timestamps_or_indices(path: Path, n_images: int, default_dt: float) -> np.ndarray:
    """Timestamps from ``path`` (one per image), or ``default_dt`` steps when it is absent."""
    if not path.is_file():
        return np.arange(n_images, dtype=np.float64) * default_dt
    stamps = read_scalar_column(path)
    if len(stamps) != n_images:
        raise ValueError(f"{path}: {len(stamps)} timestamps but {n_images} images")
    return stamps


def read_scalar_column(path: Path) -> np.ndarray:
    return np.asarray(
        [floats(path, ln, text, None)[0] for ln, text in data_lines(path)], dtype=np.float64
    )


def quaternion_to_rotation(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """(3, 3) float64 rotation of a (not necessarily normalised) Hamilton quaternion."""
    from scipy.spatial.transform import Rotation

    q = np.array([qx, qy, qz, qw], dtype=np.float64)
    if not np.isfinite(q).all() or np.linalg.norm(q) < 1e-12:
        raise ValueError(f"zero or non-finite quaternion {q.tolist()}")
    return Rotation.from_quat(q).as_matrix()


def associate_nearest(
    query: np.ndarray, reference: np.ndarray, max_dt: float
) -> np.ndarray:
    """Index of the nearest ``reference`` stamp for each ``query`` stamp, -1 if > ``max_dt``.

    Args:
        query: (N,) float64 stamps (seconds).
        reference: (M,) float64 stamps, any order.
        max_dt: largest accepted |difference| in seconds.

    Returns:
        (N,) int64 indices into ``reference`` (or -1).
    """
    query = np.asarray(query, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(reference) == 0:
        return np.full(len(query), -1, dtype=np.int64)
    order = np.argsort(reference, kind="stable")
    ref_sorted = reference[order]
    pos = np.searchsorted(ref_sorted, query)
    lo = np.clip(pos - 1, 0, len(ref_sorted) - 1)
    hi = np.clip(pos, 0, len(ref_sorted) - 1)
    nearest = np.where(np.abs(query - ref_sorted[lo]) <= np.abs(ref_sorted[hi] - query), lo, hi)
    idx = order[nearest]
    idx = np.where(np.abs(reference[idx] - query) <= max_dt, idx, -1)
    return idx.astype(np.int64)


def pose_from_tq(t, q_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*q_xyzw)
    T[:3, 3] = t
    return T


def list_images(folder: Path) -> List[Path]:
    if not folder.is_dir():
        raise FileNotFoundError(f"image folder not found: {folder}")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"no images (*.png, *.jpg, ...) in {folder}")
    return files


# --------------------------------------------------------------------------- pixer layout
