"""HPatches (Balntas et al. 2017) for equal-count keypoint selections: the layout, the per-pair
metrics and one sequence's evaluation (``pixer-cv hpatches``, issue #43).

Layout (the official download): ``ROOT/<seq>/1.ppm … 6.ppm`` (or ``.png``) and
``ROOT/<seq>/H_1_2 … H_1_6`` (3×3 text); ``v_*`` sequences change the viewpoint, ``i_*`` the
illumination. A folder may hold fewer than 6 images, never an image without its homography.

Conventions: pixel centres at integer (x, y) (OpenCV's keypoints); ``H_1_k`` maps image-1 pixel
coordinates to image k: ``p_k ~ H_1_k · (x, y, 1)ᵀ``, applied to keypoint coordinates as they
are. A point lies inside an image of width w and height h when its pixel
(floor(x + ½), floor(y + ½)) does: −½ ≤ x < w − ½ and −½ ≤ y < h − ½.

Per pair 1 → k and per selection (the keypoints of images 1 and k):

* **MMA@t** (t = 1 … 10 px) — of the matches (image 1 → k, :data:`MATCHERS`), the fraction
  whose image-1 point, warped by ``H_1_k``, lies within t px (≤) of its image-k point; a pair
  without matches scores 0;
* **corner error** — ``cv2.findHomography`` (RANSAC, :data:`RANSAC_PX` px) on the matches, then
  the mean distance between the 4 corners of image 1 mapped by the estimate and by ``H_1_k``
  (:func:`corner_error`); none (fewer than 4 matches, or no estimate) counts as a failure at
  every threshold; **homography accuracy@t** (t = 1, 3, 5 px) is the fraction of pairs with
  corner error ≤ t;
* **repeatability** — symmetric, over the overlap: the image-1 keypoints whose warp lands inside
  image k and the image-k keypoints whose inverse warp lands inside image 1; a keypoint is
  repeated when a keypoint of the other set lies within ε px (≤, distances in image k); the
  score is repeated / overlapping, both sets together (:func:`repeatability`);
* the number of matches and of keypoints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from ..protocols import Describer
from .controls import CONTROLS
from .matching import crosscheck_best_n, ratio_test_match
from .pose_quality import Choice, candidate_source, frame_selections

PathLike = Union[str, Path]

PIXEL_CONVENTION = ("pixel centres at integer (x, y) (OpenCV); H_1_k maps image-1 pixel coordinates "
                    "to image k: p_k ~ H_1_k (x, y, 1)^T")
"""The coordinate convention of every number here, in one line (printed in the report)."""

KINDS = {"v_": "viewpoint", "i_": "illumination"}
"""Sequence-name prefix → the change it measures."""

IMAGE_SUFFIXES = (".ppm", ".png")
MMA_PX = tuple(range(1, 11))
"""Thresholds (px) of the mean matching accuracy."""
HOMOGRAPHY_PX = (1, 3, 5)
"""Thresholds (px) of the homography accuracy (mean corner error)."""
RANSAC_PX = 3.0
"""``cv2.findHomography``'s RANSAC reprojection threshold (its default)."""
REPEAT_EPS_PX = 3.0
"""ε of the repeatability (SuperPoint's)."""
RATIO = 0.8
"""Lowe's ratio of the ``ratio`` matcher."""
CONTROL_NAMES = CONTROLS
"""The controls measured beside ``bare`` and the policy: :data:`pixer_cv.eval.controls.CONTROLS`
(the selections that need only points and responses), so a control added there is measured here."""


# --- layout --------------------------------------------------------------------------------

@dataclass(frozen=True)
class HSequence:
    """One HPatches sequence: image paths (index 0 = image 1) and ``homographies[k]`` = H_1_k
    ((3, 3) float64) for every other image k."""

    name: str
    path: Path
    images: Dict[int, Path]
    homographies: Dict[int, np.ndarray]

    @property
    def kind(self) -> str:
        """``"viewpoint"`` or ``"illumination"``."""
        return KINDS[self.name[:2]]

    def targets(self, max_pairs: int = 0) -> List[int]:
        """The k of the pairs 1 → k, ascending; the first ``max_pairs`` (0 = all)."""
        ks = sorted(self.homographies)
        return ks[: int(max_pairs)] if int(max_pairs) > 0 else ks

    def image(self, k: int) -> np.ndarray:
        """Image ``k`` as (H, W) uint8 greyscale."""
        img = cv2.imread(str(self.images[k]), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"{self.images[k]}: cannot be read as an image")
        return img


def _find_image(folder: Path, k: int) -> Optional[Path]:
    for suffix in IMAGE_SUFFIXES:
        p = folder / f"{k}{suffix}"
        if p.is_file():
            return p
    return None


def read_homography(path: PathLike) -> np.ndarray:
    """(3, 3) float64 from a whitespace-separated text file (ValueError when it is not an
    invertible 3×3 matrix of finite numbers)."""
    try:
        H = np.loadtxt(str(path), dtype=np.float64, ndmin=2)
    except ValueError:
        H = np.zeros(0)
    if H.shape != (3, 3) or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        raise ValueError(f"{path}: not an invertible 3x3 matrix of numbers")
    return H


def read_sequence(path: PathLike) -> HSequence:
    """The sequence in folder ``path`` (see the module docstring for the layout).

    Raises:
        FileNotFoundError: the folder does not exist.
        ValueError: a name without ``v_`` / ``i_``, or one line naming what is missing (image 1,
            a second image, an image or homography without its partner) or malformed.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"HPatches sequence folder not found: {folder}")
    if folder.name[:2] not in KINDS:
        raise ValueError(f"{folder}: an HPatches sequence name starts with {' or '.join(KINDS)}")
    ks = {int(p.stem) for p in folder.iterdir() if p.suffix in IMAGE_SUFFIXES and p.stem.isdigit()}
    ks |= {int(p.name[4:]) for p in folder.glob("H_1_*") if p.name[4:].isdigit()}
    ks.discard(1)
    missing = [] if _find_image(folder, 1) else ["image 1 (1.ppm or 1.png)"]
    if not ks:
        missing.append("a second image and its H_1_k")
    for k in sorted(ks):
        if _find_image(folder, k) is None:
            missing.append(f"image {k} ({k}.ppm or {k}.png)")
        if not (folder / f"H_1_{k}").is_file():
            missing.append(f"H_1_{k}")
    if missing:
        raise ValueError(f"{folder}: missing {', '.join(missing)}")
    images = {k: _find_image(folder, k) for k in [1, *sorted(ks)]}
    return HSequence(folder.name, folder, images,  # type: ignore[arg-type]
                     {k: read_homography(folder / f"H_1_{k}") for k in sorted(ks)})


def parse_prefixes(text: str) -> Tuple[str, ...]:
    """``"v_,i_"`` → ("v_", "i_"); an item may be a longer prefix or a full name (``v_boat``)."""
    items = tuple(s.strip() for s in str(text).split(",") if s.strip())
    if not items:
        raise ValueError("--sequences needs at least one prefix (v_, i_ or a longer one)")
    bad = [s for s in items if s[:2] not in KINDS]
    if bad:
        raise ValueError(f"unknown sequence prefix {bad[0]!r}; every item starts with {' or '.join(KINDS)}")
    return items


def _families(names: Sequence[str]) -> str:
    """``"v_ (57), i_ (59)"``: the sequence-name prefixes of ``names`` and how many start with each."""
    return ", ".join(f"{p} ({sum(n.startswith(p) for n in names)})" for p in KINDS
                     if any(n.startswith(p) for n in names))


def read_root(root: PathLike, prefixes: Sequence[str] = tuple(KINDS)) -> List[HSequence]:
    """Every sequence of ``root`` whose name starts with one of ``prefixes``, by name.

    A prefix that matches no sequence is not an error as long as another one matches (a root
    holding only ``v_*`` runs under the default ``v_,i_``); :func:`coverage` says which requested
    kinds and prefixes were absent, and the report prints it.

    Raises:
        FileNotFoundError: ``root`` does not exist. ValueError: no sequence folder at all; no
        sequence matching any of ``prefixes`` (one line, with the prefixes the root does have);
        a malformed sequence (:func:`read_sequence`).
    """
    base = Path(root)
    if not base.is_dir():
        raise FileNotFoundError(f"HPatches root not found: {base}")
    names = sorted(p.name for p in base.iterdir() if p.is_dir() and p.name[:2] in KINDS)
    if not names:
        raise ValueError(f"{base}: no HPatches sequence folder (v_* or i_*)")
    chosen = [n for n in names if any(n.startswith(p) for p in prefixes)]
    if not chosen:
        raise ValueError(f"{base}: no sequence starts with {' or '.join(repr(p) for p in prefixes)}; "
                         f"the root has {_families(names)} (see --sequences)")
    return [read_sequence(base / n) for n in chosen]


def coverage(prefixes: Sequence[str], seqs: Sequence[HSequence]) -> Dict[str, List[str]]:
    """What a run found of what it asked for: ``{"kinds_found": kinds of ``seqs``,
    "kinds_absent": requested kinds (those of ``prefixes``) without a sequence, "prefixes_absent":
    the prefixes that matched no sequence}``, kinds in :data:`KINDS` order, prefixes as given."""
    found = {s.kind for s in seqs}
    asked = {KINDS[p[:2]] for p in prefixes}
    return {"kinds_found": [k for k in KINDS.values() if k in found],
            "kinds_absent": [k for k in KINDS.values() if k in asked and k not in found],
            "prefixes_absent": [p for p in prefixes if not any(s.name.startswith(p) for s in seqs)]}


# --- geometry and metrics -------------------------------------------------------------------

def warp(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) float64: ``points`` ((N, 2) x, y) mapped by the 3×3 ``H`` (homogeneous division)."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    q = np.c_[p, np.ones(len(p))] @ np.asarray(H, np.float64).T
    return q[:, :2] / q[:, 2:3]


def inside(points: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """(N,) bool: whether each (x, y) lies in an image of ``shape`` (h, w) (the pixel-centre rule)."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    h, w = int(shape[0]), int(shape[1])
    return (p[:, 0] >= -0.5) & (p[:, 0] < w - 0.5) & (p[:, 1] >= -0.5) & (p[:, 1] < h - 0.5)


def image_corners(shape: Tuple[int, int]) -> np.ndarray:
    """(4, 2) float64 corner pixel centres of an (h, w) image: top-left, top-right,
    bottom-right, bottom-left — (0, 0), (w − 1, 0), (w − 1, h − 1), (0, h − 1)."""
    h, w = int(shape[0]), int(shape[1])
    return np.array([[0.0, 0.0], [w - 1.0, 0.0], [w - 1.0, h - 1.0], [0.0, h - 1.0]])


def corner_error(H_est: Optional[np.ndarray], H_gt: np.ndarray, shape1: Tuple[int, int]) -> float:
    """Mean distance (px, in image k) of image 1's :func:`image_corners` mapped by ``H_est`` and
    by ``H_gt``; ``inf`` when there is no estimate."""
    if H_est is None:
        return math.inf
    c = image_corners(shape1)
    return float(np.mean(np.linalg.norm(warp(H_est, c) - warp(H_gt, c), axis=1)))


def estimate_homography(p1: np.ndarray, pk: np.ndarray, threshold_px: float = RANSAC_PX
                        ) -> Optional[np.ndarray]:
    """(3, 3) float64 H with ``pk ~ H p1`` by ``cv2.findHomography`` RANSAC (OpenCV's fixed
    seed: reproducible); None with fewer than 4 matches or no estimate."""
    if len(p1) < 4:
        return None
    H, _ = cv2.findHomography(np.asarray(p1, np.float64).reshape(-1, 1, 2),
                              np.asarray(pk, np.float64).reshape(-1, 1, 2), cv2.RANSAC, float(threshold_px))
    if H is None or not np.all(np.isfinite(H)) or H.shape != (3, 3):
        return None
    return H.astype(np.float64)


def correct_counts(H: np.ndarray, p1: np.ndarray, pk: np.ndarray,
                   thresholds: Sequence[float] = MMA_PX) -> np.ndarray:
    """(T,) int64: how many matches ``p1[i] ↔ pk[i]`` ((M, 2) each) have ‖H p1 − pk‖ ≤ t."""
    if not len(p1):
        return np.zeros(len(thresholds), np.int64)
    d = np.linalg.norm(warp(H, p1) - np.asarray(pk, np.float64).reshape(-1, 2), axis=1)
    return np.array([int(np.sum(d <= float(t))) for t in thresholds], np.int64)


def repeatability(p1: np.ndarray, pk: np.ndarray, H: np.ndarray, shape1: Tuple[int, int],
                  shapek: Tuple[int, int], eps: float = REPEAT_EPS_PX) -> Tuple[float, int, int]:
    """(score, repeated, overlapping) of keypoints ``p1`` (N, 2) of image 1 and ``pk`` (M, 2) of
    image k under ``H`` = H_1_k (see the module docstring); score 0 when nothing overlaps."""
    w1 = warp(H, p1)
    a = w1[inside(w1, shapek)]
    pk = np.asarray(pk, np.float64).reshape(-1, 2)
    b = pk[inside(warp(np.linalg.inv(H), pk), shape1)]
    n = len(a) + len(b)
    if not len(a) or not len(b):
        return 0.0, 0, n
    from scipy.spatial import cKDTree  # exact nearest neighbours without an N × M matrix

    d_ab, _ = cKDTree(b).query(a, k=1)
    d_ba, _ = cKDTree(a).query(b, k=1)
    rep = int(np.sum(d_ab <= eps) + np.sum(d_ba <= eps))
    return rep / n, rep, n


Matcher = Callable[[Optional[np.ndarray], Optional[np.ndarray], int], Tuple[np.ndarray, np.ndarray]]
"""``fn(descriptors of image 1, of image k, norm)`` → (image-1 indices, image-k indices)."""

MATCHERS: Dict[str, Matcher] = {
    "mnn": lambda d1, dk, norm: crosscheck_best_n(d1, dk, norm),
    "ratio": lambda d1, dk, norm: ratio_test_match(cv2.BFMatcher(int(norm)), d1, dk, RATIO),
}
MATCHER_TEXT = {"mnn": "mutual nearest neighbours (brute force, cross-check)",
                "ratio": f"nearest neighbour in image k of each image-1 descriptor passing Lowe's ratio {RATIO:g}"}
"""What each of :data:`MATCHERS` does, as the report states it."""


def check_matchers(names: Sequence[str]) -> Tuple[str, ...]:
    """``names`` validated against :data:`MATCHERS` (ValueError naming the unknown one)."""
    out = tuple(str(n).strip().lower() for n in names if str(n).strip())
    bad = [n for n in out if n not in MATCHERS]
    if bad or not out:
        raise ValueError(f"unknown matcher {bad[0] if bad else ''!r}; choose from {', '.join(MATCHERS)}")
    return out


# --- one sequence ---------------------------------------------------------------------------

@dataclass(frozen=True)
class HPatchesConfig:
    """Settings of a run: ``matchers`` (names in :data:`MATCHERS`), ``max_pairs`` per sequence
    (0 = all), repeatability ``eps`` (px) and the ``seed`` of the ``random`` control."""

    matchers: Tuple[str, ...] = tuple(MATCHERS)
    max_pairs: int = 0
    eps: float = REPEAT_EPS_PX
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "matchers", check_matchers(self.matchers))
        if int(self.max_pairs) < 0 or not float(self.eps) > 0:
            raise ValueError(f"max_pairs must be >= 0 and eps > 0, got {self.max_pairs}, {self.eps}")


def pair_metrics(sel1: Tuple[np.ndarray, Optional[np.ndarray]], selk: Tuple[np.ndarray, Optional[np.ndarray]],
                 H: np.ndarray, shape1: Tuple[int, int], shapek: Tuple[int, int], norm: int,
                 config: HPatchesConfig) -> Dict[str, Any]:
    """One selection on one pair (each ``sel`` = (points (N, 2), descriptors (N, D) or None)):
    ``{"keypoints": [n1, nk], "repeatability", "overlap", "matchers": {name: {"matches",
    "correct": (10,) counts at MMA_PX, "corner_error": px or None}}}`` (JSON-ready)."""
    (p1, d1), (pk, dk) = sel1, selk
    score, _, overlap = repeatability(p1, pk, H, shape1, shapek, config.eps)
    out: Dict[str, Any] = {"keypoints": [len(p1), len(pk)], "repeatability": score,
                           "overlap": overlap, "matchers": {}}
    for name in config.matchers:
        i1, ik = MATCHERS[name](d1, dk, norm)
        m1, mk = p1[i1], pk[ik]
        err = corner_error(estimate_homography(m1, mk), H, shape1)
        out["matchers"][name] = {"matches": len(i1), "correct": correct_counts(H, m1, mk).tolist(),
                                 "corner_error": None if math.isinf(err) else err}
    return out


def evaluate_sequence(seq: HSequence, detector: Describer, choices: Sequence[Choice],
                      config: HPatchesConfig = HPatchesConfig(),
                      progress: Optional[Callable[[int], Any]] = None) -> Dict[str, Any]:
    """Every selection (``bare``, each choice, :data:`CONTROL_NAMES`) on every pair 1 → k of
    ``seq``, all drawn from one over-detector (:func:`~pixer_cv.eval.pose_quality.candidate_source`).

    Returns:
        ``{"sequence", "kind", "targets": [k, …], "selections": names, "per_pair": {name:
        [pair_metrics(…) per k]}}``.
    """
    rng = np.random.default_rng(config.seed)
    over = candidate_source(detector, choices)
    norm = int(detector.defaultNorm())

    def selections(image: np.ndarray) -> Dict[str, Any]:
        return frame_selections(detector, image, choices, rng, over=over, controls=CONTROL_NAMES)

    img1 = seq.image(1)
    first = selections(img1)
    per: Dict[str, List[Dict[str, Any]]] = {name: [] for name in first}
    targets = seq.targets(config.max_pairs)
    for k in targets:
        imgk = seq.image(k)
        cur = selections(imgk)
        for name, records in per.items():
            records.append(pair_metrics(first[name], cur[name], seq.homographies[k], img1.shape[:2],
                                          imgk.shape[:2], norm, config))
        if progress is not None:
            progress(1)
    return {"sequence": seq.name, "kind": seq.kind, "targets": targets, "selections": list(per),
            "per_pair": per}
