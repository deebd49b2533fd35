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
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Union

import numpy as np

from ..registry import Registry

PathLike = Union[str, Path]

from .images import IMAGE_SUFFIXES  # noqa: E402  (one definition)

# Published TUM RGB-D intrinsics of the (uncalibrated, distorted) colour cameras.
TUM_CAMERAS = {
    "FR1": (517.3, 516.5, 318.6, 255.3),
    "FR2": (520.9, 521.0, 325.1, 249.7),
    "FR3": (535.4, 539.2, 320.1, 247.6),
}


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
def _require_file(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"required file not found: {path}")
    return path


def _data_lines(path: Path, comment: str = "#") -> List[tuple]:
    """(line number, stripped text) of non-empty, non-comment lines."""
    out = []
    with open(_require_file(path), "r", encoding="utf-8") as fh:
        for lineno, raw in enumerate(fh, 1):
            text = raw.strip()
            if text and not text.startswith(comment):
                out.append((lineno, text))
    return out


def _floats(path: Path, lineno: int, text: str, n: Optional[int], sep: Optional[str] = None):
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
    rows = [_floats(path, ln, text, 12) for ln, text in _data_lines(path)]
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
    lines = _data_lines(path)
    if not lines:
        raise ValueError(f"{path}: empty calibration file, expected 'fx fy cx cy'")
    ln, text = lines[0]
    values = _floats(path, ln, text, None)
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


def _timestamps(path: Path, n_images: int, default_dt: float) -> np.ndarray:
    """Timestamps from ``path`` (one per image), or ``default_dt`` steps when it is absent."""
    if not path.is_file():
        return np.arange(n_images, dtype=np.float64) * default_dt
    stamps = _read_scalar_column(path)
    if len(stamps) != n_images:
        raise ValueError(f"{path}: {len(stamps)} timestamps but {n_images} images")
    return stamps


def _read_scalar_column(path: Path) -> np.ndarray:
    return np.asarray(
        [_floats(path, ln, text, None)[0] for ln, text in _data_lines(path)], dtype=np.float64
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


def _pose_from_tq(t, q_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*q_xyzw)
    T[:3, 3] = t
    return T


def _list_images(folder: Path) -> List[Path]:
    if not folder.is_dir():
        raise FileNotFoundError(f"image folder not found: {folder}")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"no images (*.png, *.jpg, ...) in {folder}")
    return files


# --------------------------------------------------------------------------- pixer layout
def _detect_pixer(path: Path) -> bool:
    return (path / "images").is_dir() and (path / "poses.txt").is_file()


def _load_pixer(path: Path, **_: object) -> Sequence:
    images = _list_images(path / "images")
    poses = read_kitti_poses(path / "poses.txt")
    if len(poses) != len(images):
        raise ValueError(
            f"{path / 'poses.txt'}: {len(poses)} poses but {len(images)} images in "
            f"{path / 'images'}"
        )
    K = read_intrinsics(path / "calib.txt")
    stamps = _timestamps(path / "timestamps.txt", len(images), 1.0)
    return Sequence(path.name, images, K, poses, stamps, "pixer")


FORMATS.register(
    "pixer",
    SequenceFormat(_detect_pixer, _load_pixer, "images/ + poses.txt + calib.txt [+ timestamps.txt]"),
)


# --------------------------------------------------------------------------- KITTI odometry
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
    for ln, text in _data_lines(path):
        if text.startswith("P0:"):
            P = np.asarray(_floats(path, ln, text[3:], 12), dtype=np.float64).reshape(3, 4)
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
    images = _list_images(seq_dir / "image_0")
    K = read_kitti_p0(seq_dir / "calib.txt")
    pose_file = root / "poses" / f"{seq_id}.txt"
    if not pose_file.is_file():
        raise FileNotFoundError(
            f"ground-truth poses not found: {pose_file} (KITTI provides poses for 00-10 only)"
        )
    poses = read_kitti_poses(pose_file)
    if len(poses) != len(images):
        raise ValueError(f"{pose_file}: {len(poses)} poses but {len(images)} images in {seq_dir / 'image_0'}")
    stamps = _timestamps(seq_dir / "times.txt", len(images), 0.1)
    return Sequence(f"kitti_{seq_id}", images, K, poses, stamps, "kitti")


FORMATS.register(
    "kitti",
    SequenceFormat(_detect_kitti, _load_kitti, "KITTI odometry: sequences/NN/image_0 + poses/NN.txt"),
)


# --------------------------------------------------------------------------- TUM RGB-D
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
    for ln, text in _data_lines(rgb_file):
        parts = text.split()
        if len(parts) < 2:
            raise ValueError(f"{rgb_file}:{ln}: expected 'timestamp filename', got {text!r}")
        stamps.append(_floats(rgb_file, ln, parts[0], 1)[0])
        files.append(path / parts[1])
    if not files:
        raise ValueError(f"{rgb_file}: no image entries")
    gt_file = path / "groundtruth.txt"
    gt = np.asarray([_floats(gt_file, ln, text, 8) for ln, text in _data_lines(gt_file)])
    if len(gt) == 0:
        raise ValueError(f"{gt_file}: no poses")
    idx = associate_nearest(np.asarray(stamps), gt[:, 0], max_dt)
    keep = np.flatnonzero(idx >= 0)
    if len(keep) == 0:
        raise ValueError(
            f"{path}: no image in rgb.txt has a groundtruth.txt stamp within {max_dt} s"
        )
    poses = np.stack([_pose_from_tq(gt[idx[i], 1:4], gt[idx[i], 4:8]) for i in keep])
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
def _euroc_mav0(path: Path) -> Path:
    return path / "mav0" if (path / "mav0").is_dir() else path


def _detect_euroc(path: Path) -> bool:
    return (_euroc_mav0(path) / "cam0" / "data.csv").is_file()


def _yaml_numbers(path: Path, key: str) -> List[float]:
    """Numbers of ``key: [..]`` or ``key: {.., data: [..]}`` in a flat EuRoC sensor.yaml."""
    text = _require_file(path).read_text(encoding="utf-8")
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
    for ln, text in _data_lines(cam_csv):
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
    for ln, text in _data_lines(gt_csv):
        values = _floats(gt_csv, ln, text, None, sep=",")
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
        T_WB = _pose_from_tq(r[1:4], (r[5], r[6], r[7], r[4]))  # EuRoC stores q as w x y z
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
