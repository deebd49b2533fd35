"""The pose core of the VO front-ends: two-view relative pose, the tracker that composes
poses along a sequence, the per-frame log both front-ends append to, and the result.

Pose convention. ``cv2.recoverPose(E, points1=cur, points2=ref)`` returns ``(R, t)`` with
``X_ref = R · X_cur + t`` (OpenCV: the change of basis from the first camera's
coordinates, here ``cur``, to the second's, ``ref``); i.e. ``[R|t]`` is the pose of the
current camera in the reference camera's frame, ``T_ref_cur``. The camera-to-world pose
is therefore ``T_wc_cur = T_wc_ref · [R | s·t]`` (see :func:`compose_pose`;
``tests/eval/test_vo.py`` checks this against exact synthetic projections, and that the
inverse composition fails).

Seeds. OpenCV's ``cv2.RANSAC`` essential-matrix estimator uses a fixed internal RNG,
so ``cv2.setRNGSeed`` alone does not change its result. Seed 0 is the plain, deterministic
OpenCV run (correspondences in matcher order). For seeds ≥ 1 the correspondences are
shuffled with a generator seeded from ``(seed, frame)`` before each call, which draws other
RANSAC sample sets: on KITTI 00 the ATE of one detector varies 2–4× across seeds, so compare
medians over seeds, and prefer RPE for small differences.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple, Union

import cv2
import numpy as np

from ..protocols import Feature2DLike, recorded_area
from .matching import ORDERS
from .metrics import ate_rmse, rpe, trajectory_length
from .two_view import DISTANCE_THRESH, recover_pose

if TYPE_CHECKING:  # annotations only
    from ..data.sequences import Sequence

SequenceLike = Union["Sequence", str, Path]
"""A loaded :class:`~pixer_cv.data.sequences.Sequence`, or the path of one."""

Control = Tuple[str, float]
"""``("random", fraction)`` or ``("response", fraction)``."""
MATCHERS = ("ratio", "crosscheck")
"""Matchers of the matching front-end (:class:`VOConfig` ``matcher``)."""

ESTIMATORS = ("ransac", "usac", "prosac")
"""Essential-matrix estimators: ``ransac`` = ``cv2.RANSAC`` (the pySLAM-style default);
``usac`` = OpenCV's USAC (uniform sampling, MSAC score, local optimisation); ``prosac`` = the
same USAC with PROSAC sampling, which draws early samples from the top of the correspondence
order (so order them best-first, e.g. ``order="featureness"``). Comparing ``prosac`` with
``usac`` isolates the effect of the ordering."""

DEFAULT_ESTIMATOR = "ransac"
"""The one estimator default of every instrument (``pixer-cv vo``, ``table``, ``pose-quality``):
plain ``cv2.RANSAC``, what both third-party VOs call, and the only one whose seeds shuffle the
correspondences (USAC keeps the input order: its seeds give one result)."""



@dataclass
class RelativePose:
    """Two-view relative pose from an essential matrix.

    Attributes:
        R: (3, 3) float64 rotation and ``t``: (3,) float64 unit translation with
            ``X_ref = R · X_cur + t`` (the pose of the current camera in the reference one).
        inliers: (M,) bool RANSAC inlier flags, in the order of the input points.
        n_inliers: number of RANSAC inliers.
    """

    R: np.ndarray
    t: np.ndarray
    inliers: np.ndarray
    n_inliers: int

    @property
    def T_ref_cur(self) -> np.ndarray:
        """(4, 4) float64 ``[R | t]`` (unit-norm translation)."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T


@dataclass(frozen=True)
class VOConfig:
    """Settings of the pose core and the matching front-end (validated once, here).

    Attributes:
        ratio: Lowe ratio-test threshold of the matcher.
        min_shift_px / min_inliers: skip rule (median match shift below it, or fewer RANSAC
            inliers → the frame keeps the reference pose).
        prob / threshold_px: RANSAC confidence and pixel threshold.
        estimator: one of :data:`ESTIMATORS`.
        order: correspondence order handed to the estimator, one of :data:`ORDERS`.
        matcher: ``"ratio"`` (kNN + Lowe ratio test) or ``"crosscheck"`` (brute force with
            cross-check, the ``best_n`` smallest distances: how much client code matches;
            frames with fewer than ``best_n`` matches are counted in ``extra["short_frames"]``
            — where such code indexes the N-th match, it would crash there).
        best_n: matches kept by the ``crosscheck`` matcher (0 = all).
    """

    ratio: float = 0.8
    min_shift_px: float = 1.5
    min_inliers: int = 5
    prob: float = 0.999
    threshold_px: float = 1.0
    estimator: str = DEFAULT_ESTIMATOR
    order: str = "none"
    matcher: str = "ratio"
    best_n: int = 0
    norm: int = cv2.NORM_HAMMING  # the crosscheck matcher's norm (run_vo sets the detector's)

    def __post_init__(self) -> None:
        if self.matcher not in MATCHERS:
            raise ValueError(f"unknown matcher {self.matcher!r}; choose from {MATCHERS}")
        if int(self.best_n) < 0 or (self.matcher == "ratio" and int(self.best_n) != 0):
            raise ValueError("best_n must be ≥ 0, and is only used by the crosscheck matcher")
        if self.matcher == "crosscheck" and self.order != "none":
            raise ValueError("the crosscheck matcher keeps its distance order: use order='none'")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.estimator!r}; choose from {ESTIMATORS}")
        if self.order not in ORDERS:
            raise ValueError(f"unknown order {self.order!r}; choose from {ORDERS}")
        if not 0.0 < float(self.ratio) <= 1.0 or not 0.0 < float(self.prob) < 1.0:
            raise ValueError(f"ratio must be in (0, 1] and prob in (0, 1), got {self.ratio}, {self.prob}")
        if float(self.threshold_px) <= 0 or int(self.min_inliers) < 5 or float(self.min_shift_px) < 0:
            raise ValueError("threshold_px must be > 0, min_inliers ≥ 5, min_shift_px ≥ 0")

    def with_options(self, **options: Any) -> "VOConfig":
        """A copy with some fields replaced (unknown names raise TypeError)."""
        return replace(self, **options) if options else self


def frame_seed(seed: int, frame: int) -> int:
    """Deterministic 31-bit seed for one RANSAC call of run ``seed`` at ``frame``."""
    state = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(frame)]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


def estimate_relative_pose(pts_ref: np.ndarray, pts_cur: np.ndarray, K: np.ndarray, *,
                           seed: Optional[int] = 0, prob: float = 0.999, threshold_px: float = 1.0,
                           distance_thresh: float = DISTANCE_THRESH, estimator: str = DEFAULT_ESTIMATOR
                           ) -> Optional[RelativePose]:
    """Essential matrix (RANSAC) + ``recoverPose`` for matched pixel coordinates.

    Args:
        pts_ref / pts_cur: (M, 2) float pixel coordinates in the reference (previous) and the
            current frame; K: (3, 3) intrinsics.
        seed: RNG seed (``cv2.setRNGSeed`` and the shuffle of the correspondences); None
            keeps the input order and OpenCV's RNG state.
        prob / threshold_px: RANSAC confidence and inlier threshold (pixels).
        distance_thresh: ``recoverPose``'s cheirality depth limit, in baselines. OpenCV's
            default (50) ignores every point farther than 50 baselines — with small hand-held
            baselines all of them, and an arbitrary decomposition is returned (observed:
            180-degree flips on the desk). The large default keeps every inlier voting.
        estimator: one of :data:`ESTIMATORS`. ``usac``/``prosac`` keep the input order
            (PROSAC relies on it) and take ``seed`` as USAC's generator state.

    Returns:
        :class:`RelativePose`, or None when there are fewer than 5 points or no solution.
    """
    pts_ref, pts_cur = (np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 2) for p in (pts_ref, pts_cur))
    if pts_ref.shape != pts_cur.shape:
        raise ValueError(f"pts_ref {pts_ref.shape} and pts_cur {pts_cur.shape} differ")
    m = len(pts_ref)
    if m < 5:
        return None
    K = np.asarray(K, dtype=np.float64)
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {ESTIMATORS}")
    if seed is not None and estimator == "ransac":
        cv2.setRNGSeed(int(seed))
        perm = np.random.default_rng(int(seed)).permutation(m)
    else:
        perm = np.arange(m)
    ref_p = np.ascontiguousarray(pts_ref[perm])
    cur_p = np.ascontiguousarray(pts_cur[perm])
    E, mask = _essential(cur_p, ref_p, K, estimator, prob, threshold_px, seed)
    if E is None or mask is None or E.shape[0] < 3:
        return None
    E = E[:3]
    R, t, _ = recover_pose(E, cur_p, ref_p, K, mask, distance_thresh=distance_thresh)
    inl_perm = mask.ravel() > 0
    inliers = np.zeros(m, dtype=bool)
    inliers[perm] = inl_perm
    norm = np.linalg.norm(t)
    if not np.isfinite(norm) or norm < 1e-12:
        return None
    return RelativePose(R.astype(np.float64), t / norm, inliers, int(inl_perm.sum()))


def _essential(cur_p: np.ndarray, ref_p: np.ndarray, K: np.ndarray, estimator: str, prob: float,
               threshold_px: float, seed: Optional[int]) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """``cv2.findEssentialMat`` with the chosen estimator → (E, inlier mask)."""
    if estimator == "ransac":
        return cv2.findEssentialMat(cur_p, ref_p, K, cv2.RANSAC, prob, threshold_px)
    params = cv2.UsacParams()
    params.sampler = cv2.SAMPLING_PROSAC if estimator == "prosac" else cv2.SAMPLING_UNIFORM
    params.confidence = float(prob)
    params.threshold = float(threshold_px)
    params.randomGeneratorState = int(seed or 0) & 0x7FFFFFFF
    return cv2.findEssentialMat(cur_p, ref_p, K, K, None, None, params)


def compose_pose(T_wc_ref: np.ndarray, rel: RelativePose, scale: float) -> np.ndarray:
    """Camera-to-world pose of the current frame: ``T_wc_ref · [R | scale · t]``.

    Args:
        T_wc_ref: (4, 4) camera-to-world pose of the reference frame.
        rel: relative pose from :func:`estimate_relative_pose`.
        scale: metric length of the translation (ground-truth centre distance).

    Returns:
        (4, 4) float64 camera-to-world pose.
    """
    T = rel.T_ref_cur
    T[:3, 3] *= scale
    return np.asarray(T_wc_ref, dtype=np.float64) @ T


# --------------------------------------------------------------------------- results
@dataclass
class VOResult:
    """Outcome of one VO run.

    Attributes:
        poses: (N, 4, 4) float64 estimated camera-to-world poses (frame 0 = ground truth).
        gt_poses: (N, 4, 4) float64 ground truth.
        ate_rmse_m: ATE RMSE after SE(3) Umeyama alignment, metres.
        rpe_rot_deg / rpe_trans_dir_deg: see :func:`pixer_cv.eval.metrics.rpe`.
        kp_mean: mean keypoints per frame (after any control), over all frames.
        frame_ms_median / frame_ms_mean: per-frame time (detect + describe [+ PIXER] +
            match + pose, not image decoding) over frames 1..N-1 (frame 0 has no matching).
        n_keypoints, n_matches, n_inliers: (N,) int64 per-frame counts.
        frame_ms: (N,) float64 per-frame times.
        updated: (N,) bool, whether the frame's pose was estimated (False = skipped).
        mask_area_pct: mean kept-area percentage of the detector's ``last_featureness.mask``,
            when the detector exposes one.
    """

    sequence: str
    detector: str
    seed: int
    poses: np.ndarray
    gt_poses: np.ndarray
    ate_rmse_m: float
    rpe_rot_deg: float
    rpe_trans_dir_deg: float
    kp_mean: float
    frame_ms_median: float
    frame_ms_mean: float
    n_keypoints: np.ndarray
    n_matches: np.ndarray
    n_inliers: np.ndarray
    frame_ms: np.ndarray
    updated: np.ndarray
    trajectory_length_m: float
    control: Optional[Control] = None
    mask_area_pct: Optional[float] = None
    extra: Dict[str, Any] = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return len(self.poses)

    def summary(self) -> Dict[str, Any]:
        """JSON-friendly scalar summary."""
        out: Dict[str, Any] = {
            "sequence": self.sequence,
            "detector": self.detector,
            "seed": self.seed,
            "frames": self.frames,
            "rmse_m": self.ate_rmse_m,
            "rpe_rot_deg": self.rpe_rot_deg,
            "rpe_trans_dir_deg": self.rpe_trans_dir_deg,
            "kp_mean": self.kp_mean,
            "frame_ms_median": self.frame_ms_median,
            "frame_ms_mean": self.frame_ms_mean,
            "matches_mean": float(np.mean(self.n_matches[1:])) if self.frames > 1 else 0.0,
            "inliers_mean": float(np.mean(self.n_inliers[1:])) if self.frames > 1 else 0.0,
            "skipped_frames": int(self.frames - 1 - self.updated[1:].sum()) if self.frames > 1 else 0,
            "trajectory_length_m": self.trajectory_length_m,
            "control": list(self.control) if self.control else None,
        }
        if "short_frames" in self.extra:
            out["short_frames"] = int(self.extra["short_frames"])
        if self.mask_area_pct is not None:
            out["mask_area_pct"] = self.mask_area_pct
        return out


# --------------------------------------------------------------------------- core tracker
class Tracker:
    """Reference-frame bookkeeping and pose composition shared by all front-ends.

    ``ref`` is the index of the reference frame; ``ref_frame`` the front-end's record of it
    (e.g. :class:`FrameFeatures`), kept here so there is one reference, not two.
    """

    def __init__(self, K: np.ndarray, gt_poses: np.ndarray, seed: int,
                 config: "VOConfig" = None) -> None:
        self.config = config if config is not None else VOConfig()
        self.K = np.asarray(K, dtype=np.float64)
        self.gt = np.asarray(gt_poses, dtype=np.float64)
        self.centres = self.gt[:, :3, 3]
        self.seed = seed
        self.poses = np.zeros_like(self.gt)
        self.poses[0] = self.gt[0]
        self.ref = 0
        self.ref_frame: object = None

    def set_reference(self, k: int, frame: object = None) -> None:
        """Make frame ``k`` (and its record) the reference of the next frames."""
        self.ref, self.ref_frame = k, frame

    def step(self, k: int, pts_ref: np.ndarray, pts_cur: np.ndarray) -> Tuple[int, bool]:
        """Try to estimate frame ``k`` from correspondences with the reference frame.

        Returns:
            (number of RANSAC inliers, whether the pose was updated). The caller moves the
            reference (:meth:`set_reference`); the pose of a skipped frame is the reference's.
        """
        cfg = self.config
        n_inl = 0
        updated = False
        if len(pts_cur) >= 5:
            shift = float(np.median(np.linalg.norm(pts_cur - pts_ref, axis=1)))
            if shift >= cfg.min_shift_px:
                rel = estimate_relative_pose(
                    pts_ref,
                    pts_cur,
                    self.K,
                    seed=frame_seed(self.seed, k) if self.seed != 0 else None,
                    prob=cfg.prob,
                    threshold_px=cfg.threshold_px,
                    estimator=cfg.estimator,
                )
                if rel is not None:
                    n_inl = rel.n_inliers
                    if n_inl >= cfg.min_inliers:
                        scale = float(np.linalg.norm(self.centres[k] - self.centres[self.ref]))
                        self.poses[k] = compose_pose(self.poses[self.ref], rel, scale)
                        updated = True
        if not updated:
            self.poses[k] = self.poses[self.ref]
        return n_inl, updated


@dataclass
class FrameLog:
    """What a front-end records per frame, and the :class:`VOResult` it yields.

    Attributes:
        keypoints / matches / inliers: per-frame counts (the front-end's meaning: KLT
            counts tracked points as both keypoints and matches).
        times_ms: per-frame cost (detect + describe [+ PIXER] + match + pose).
        updated: whether the frame's pose was estimated.
        mask_pct: kept-area percentages of the detector's F, when it has one.
        short_frames: frames with fewer matches than a ``best_n`` client needs.
    """

    keypoints: List[int] = field(default_factory=list)
    matches: List[int] = field(default_factory=list)
    inliers: List[int] = field(default_factory=list)
    times_ms: List[float] = field(default_factory=list)
    updated: List[bool] = field(default_factory=list)
    mask_pct: List[float] = field(default_factory=list)
    short_frames: int = 0

    def add(self, keypoints: int, matches: int, inliers: int, ms: float, updated: bool) -> None:
        """One frame's counts, cost and outcome."""
        self.keypoints.append(int(keypoints))
        self.matches.append(int(matches))
        self.inliers.append(int(inliers))
        self.times_ms.append(float(ms))
        self.updated.append(bool(updated))

    def note_mask(self, detector: Feature2DLike) -> None:
        """Record the kept-area percentage of ``detector``'s last F (replays report theirs)."""
        pct = mask_area_pct(detector)
        if pct is not None:
            self.mask_pct.append(float(pct))

    def result(self, tracker: Tracker, sequence: str, detector: str, seed: int,
               control: Optional[Control]) -> VOResult:
        """The :class:`VOResult` of the frames logged (metrics against the tracker's GT)."""
        poses, gt = tracker.poses, tracker.gt
        r = rpe(poses, gt)
        t = np.asarray(self.times_ms, dtype=np.float64)
        t_stats = t[1:] if len(t) > 1 else t
        return VOResult(
            sequence=sequence, detector=detector, seed=seed, poses=poses, gt_poses=gt,
            ate_rmse_m=ate_rmse(poses, gt, align=True, with_scale=False),
            rpe_rot_deg=r.rot_deg, rpe_trans_dir_deg=r.trans_dir_deg,
            kp_mean=float(np.mean(self.keypoints)) if self.keypoints else 0.0,
            frame_ms_median=float(np.median(t_stats)) if len(t_stats) else 0.0,
            frame_ms_mean=float(np.mean(t_stats)) if len(t_stats) else 0.0,
            n_keypoints=np.asarray(self.keypoints, dtype=np.int64),
            n_matches=np.asarray(self.matches, dtype=np.int64),
            n_inliers=np.asarray(self.inliers, dtype=np.int64),
            frame_ms=t, updated=np.asarray(self.updated, dtype=bool),
            trajectory_length_m=trajectory_length(gt), control=control,
            mask_area_pct=float(np.mean(self.mask_pct)) if self.mask_pct else None,
        )


def mask_area_pct(detector: Feature2DLike) -> Optional[float]:
    """Kept-area percentage of ``detector``'s last F: recorded by a replay, else read from a
    wrapper's last featureness (None when the detector has neither)."""
    recorded = recorded_area(detector)  # a replayed detector
    if recorded is not None:
        return recorded
    from .replay import featureness_area_pct

    return featureness_area_pct(detector)


def control_rng(seed: int) -> np.random.Generator:
    """The random control's generator of run ``seed`` (both front-ends)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5EED]))


def open_sequence(sequence: SequenceLike, max_frames: Optional[int]) -> "Sequence":
    """A :class:`~pixer_cv.data.sequences.Sequence` (loaded when given a path), cut to
    ``max_frames``."""
    if not hasattr(sequence, "image"):
        from ..data.sequences import load_sequence

        sequence = load_sequence(sequence)
    return sequence.head(max_frames) if max_frames is not None else sequence
