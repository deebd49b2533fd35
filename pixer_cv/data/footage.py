"""A rig's own footage for ``pixer-cv calibrate`` (issue #28): frames in order, intrinsics if
known, and **never** a pose.

Three sources are understood:

* a folder of images (``*.png``, ``*.jpg``…, sorted by name; sub-folders are not searched);
* a sequence folder: ``images/`` (or ``image_0/``) plus an optional ``calib.txt``
  (``fx fy cx cy``). Any ``poses.txt``/``groundtruth.txt`` beside them is not opened;
* a video file (anything ``cv2.VideoCapture`` decodes: ``.mp4``, ``.avi``, ``.mkv``…).

Frames are read as 8-bit greyscale, each once (videos are decoded sequentially and kept in
memory: calibration uses a few hundred frames). ``frames=(start, stop)`` and ``stride`` cut the
footage before anything is read.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple, Union

import cv2
import numpy as np

from .images import IMAGE_SUFFIXES
from .sequences.base import read_intrinsics

PathLike = Union[str, Path]

IMAGE_SUBFOLDERS = ("images", "image_0")
"""Where a sequence folder keeps its frames (this project's layout, KITTI's ``image_0``)."""


@dataclass
class Footage:
    """Frames of one camera, in order.

    Attributes:
        name: the source's name (folder or file stem).
        source: where the frames come from.
        K: (3, 3) float64 intrinsics, or None (unknown).
        intrinsics_from: how K was obtained ("calib.txt", "given", or "none").
        frame_ids: (N,) the source index of each frame (after ``frames`` and ``stride``).
        truncated: a video was decoded only up to ``max_video_frames`` kept frames.
    """

    name: str
    source: str
    K: Optional[np.ndarray]
    intrinsics_from: str
    frame_ids: List[int]
    truncated: bool = False
    _files: Optional[List[Path]] = None
    _decoded: Optional[List[np.ndarray]] = None

    def __len__(self) -> int:
        return len(self.frame_ids)

    def content_digest(self) -> str:
        """A digest of what the frames *are* (issue #35): each image file's bytes (a folder) or
        each decoded frame's pixels (a video), in order, and the intrinsics. Re-recorded footage
        in the same place gets another digest; the same footage by another path the same."""
        import hashlib

        h = hashlib.blake2b(digest_size=12)
        h.update(repr(None if self.K is None else np.round(np.asarray(self.K, np.float64), 9).tolist()).encode())
        if self._decoded is not None:
            for frame in self._decoded:
                h.update(repr(frame.shape).encode())
                h.update(np.ascontiguousarray(frame).tobytes())
        else:
            for path in self._files or []:
                h.update(Path(path).read_bytes())
        return h.hexdigest()

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` (0-based, after the cut) as (H, W) uint8."""
        if not 0 <= int(i) < len(self):
            raise IndexError(f"frame {i} out of range (0..{len(self) - 1})")
        if self._decoded is not None:
            return self._decoded[int(i)]
        path = self._files[int(i)]  # type: ignore[index]
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"could not decode image {path}")
        return img


def _check_cut(frames: Optional[Tuple[int, int]], stride: int) -> None:
    if frames is not None and (int(frames[0]) < 0 or int(frames[1]) <= int(frames[0])):
        raise ValueError(f"frames must be START:STOP with 0 <= START < STOP, got {frames[0]}:{frames[1]}")
    if int(stride) < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")


def _cut(n: int, frames: Optional[Tuple[int, int]], stride: int) -> List[int]:
    _check_cut(frames, stride)
    start, stop = (0, n) if frames is None else (int(frames[0]), int(frames[1]))
    return list(range(start, min(stop, n), int(stride)))


def _image_files(folder: Path) -> List[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def intrinsics_matrix(fx: float, fy: Optional[float] = None, cx: Optional[float] = None,
                      cy: Optional[float] = None, shape: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """(3, 3) K from ``fx`` (``fy`` = ``fx``, principal point = the image centre of ``shape``
    (H, W) when not given)."""
    if not float(fx) > 0 or (fy is not None and not float(fy) > 0):
        raise ValueError(f"focal lengths must be positive, got fx={fx}, fy={fy}")
    if (cx is None or cy is None) and shape is None:
        raise ValueError("give cx and cy, or the image shape for a centred principal point")
    h, w = (shape if shape is not None else (0, 0))
    return np.array([[float(fx), 0.0, float(w) / 2.0 if cx is None else float(cx)],
                     [0.0, float(fx if fy is None else fy), float(h) / 2.0 if cy is None else float(cy)],
                     [0.0, 0.0, 1.0]])


MAX_VIDEO_FRAMES = 3000
"""A video is decoded into memory up to this many kept frames (then the rest is left unread and
``Footage.truncated`` says so): a long recording does not fill the machine's memory."""


def open_footage(path: PathLike, *, frames: Optional[Tuple[int, int]] = None, stride: int = 1,
                 K: Optional[np.ndarray] = None, max_video_frames: int = MAX_VIDEO_FRAMES) -> Footage:
    """Open a folder of images, a sequence folder or a video (see the module docstring).

    Args:
        path: the source (``"sample"``: the bundled sequence, as for every other command).
        frames: (start, stop) source frame indices to use (stop exclusive), or None for all.
        stride: take every ``stride``-th frame of that range.
        K: (3, 3) intrinsics that override any ``calib.txt``.
        max_video_frames: a video stops being decoded after this many kept frames.

    Raises:
        FileNotFoundError: ``path`` does not exist; ValueError: no frames there, a video that
        cannot be decoded, or a bad cut.
    """
    if str(path) == "sample" and not Path(path).exists():  # the bundled sequence, as every command takes it
        from .sequences import sample_path

        path = sample_path()
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"footage not found: {path}")
    given = None if K is None else np.asarray(K, np.float64).reshape(3, 3)
    if path.is_dir():
        folder = next((path / s for s in IMAGE_SUBFOLDERS if (path / s).is_dir()), path)
        files = _image_files(folder)
        if not files:
            raise ValueError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in {folder} "
                             f"(a folder of images, a sequence folder with {'/ or '.join(IMAGE_SUBFOLDERS)}/, "
                             "or a video file)")
        ids = _cut(len(files), frames, stride)
        calib = path / "calib.txt"
        if given is not None:
            k, how = given, "given"
        elif calib.is_file():
            k, how = read_intrinsics(calib), "calib.txt"
        else:
            k, how = None, "none"
        return Footage(path.name, str(path), k, how, ids, _files=[files[i] for i in ids])
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise ValueError(f"{path}: not a folder and not a video OpenCV can open")
    decoded: List[np.ndarray] = []
    ids: List[int] = []
    truncated = False
    try:
        _check_cut(frames, stride)
        start, stop = (0, 1 << 62) if frames is None else (int(frames[0]), int(frames[1]))
        index = 0
        while index < stop:
            ok, frame = cap.read()
            if not ok:
                break
            if index >= start and (index - start) % int(stride) == 0:
                if len(decoded) >= int(max_video_frames):
                    truncated = True
                    break
                decoded.append(frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
                ids.append(index)
            index += 1
    finally:
        cap.release()
    if not decoded:
        raise ValueError(f"{path}: no frames decoded (in the range asked for)")
    return Footage(path.stem, str(path), given, "given" if given is not None else "none", ids,
                   truncated=truncated, _decoded=decoded)
