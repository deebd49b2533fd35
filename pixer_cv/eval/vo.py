"""Frame-to-frame monocular visual odometry for evaluating feature detectors.

The pipeline follows the classic "pySLAM-style" essential-matrix VO (re-implemented here
from its description): per frame, detect and describe with any object exposing
``detectAndCompute(image, mask)`` and ``defaultNorm()`` (an OpenCV ``Feature2D``, a
``pixer_cv.features`` entry, or a ``pixer_cv.wrap(...)`` detector); brute-force kNN
matching (k=2) against the reference frame with Lowe's ratio test (0.8);
``cv2.findEssentialMat(cur, ref, K, RANSAC, 0.999, 1.0)``; ``cv2.recoverPose`` (with a
large cheirality depth limit, see :func:`estimate_relative_pose`); the
translation is scaled by the ground-truth distance between the two camera centres.
When the median pixel shift of the matches is below 1.5 px, or RANSAC keeps fewer than
5 inliers, the frame's update is skipped: its pose is that of the reference frame and
the next frame is matched against the same reference.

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

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Dict, List, Optional, Tuple

import cv2
import numpy as np

from ..runtime.preprocess import pixel_index
from ..features import detector_name
from .matching import ORDERS, crosscheck_best_n, ratio_test_match
from .metrics import ate_rmse, rpe, trajectory_length
from .selection import CONTROLS, select

Control = Tuple[str, float]
"""``("random", fraction)`` or ``("response", fraction)``."""

KeepMaskFn = Callable[[int, np.ndarray], Optional[np.ndarray]]
"""``fn(frame_index, image) -> (H, W) mask`` (non-zero = keep) or None for "keep all"."""


MATCHERS = ("ratio", "crosscheck")
"""Matchers of the matching front-end (:class:`VOConfig` ``matcher``)."""

ESTIMATORS = ("ransac", "usac", "prosac")
"""Essential-matrix estimators: ``ransac`` = ``cv2.RANSAC`` (the pySLAM-style default);
``usac`` = OpenCV's USAC (uniform sampling, MSAC score, local optimisation); ``prosac`` = the
same USAC with PROSAC sampling, which draws early samples from the top of the correspondence
order (so order them best-first, e.g. ``order="featureness"``). Comparing ``prosac`` with
``usac`` isolates the effect of the ordering."""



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
    estimator: str = "ransac"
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


def estimate_relative_pose(
    pts_ref: np.ndarray,
    pts_cur: np.ndarray,
    K: np.ndarray,
    *,
    seed: Optional[int] = 0,
    prob: float = 0.999,
    threshold_px: float = 1.0,
    distance_thresh: float = 1e9,
    estimator: str = "ransac",
) -> Optional[RelativePose]:
    """Essential matrix (RANSAC) + ``recoverPose`` for matched pixel coordinates.

    Args:
        pts_ref: (M, 2) float pixel coordinates in the reference (previous) frame.
        pts_cur: (M, 2) float pixel coordinates of the same points in the current frame.
        K: (3, 3) intrinsics.
        seed: RNG seed (``cv2.setRNGSeed`` and the shuffle of the correspondences); None
            keeps the input order and OpenCV's RNG state.
        prob: RANSAC confidence.
        threshold_px: RANSAC inlier threshold in pixels.
        distance_thresh: ``recoverPose``'s cheirality depth limit, in baselines. OpenCV's
            default (50, used by the plain ``recoverPose(E, p1, p2, K)`` call) ignores every
            point farther than 50 baselines; with small hand-held baselines that is all of
            them, and OpenCV then returns an arbitrary one of the four decompositions
            (observed: 180-degree flips on the checkerboard-desk sequence). The large
            default keeps all RANSAC inliers voting; on KITTI results are unchanged.
        estimator: one of :data:`ESTIMATORS`. ``usac``/``prosac`` keep the input order
            (PROSAC relies on it) and take ``seed`` as USAC's generator state.

    Returns:
        :class:`RelativePose`, or None when there are fewer than 5 points or no solution.
    """
    pts_ref = np.ascontiguousarray(pts_ref, dtype=np.float64).reshape(-1, 2)
    pts_cur = np.ascontiguousarray(pts_cur, dtype=np.float64).reshape(-1, 2)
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
    if estimator == "ransac":
        E, mask = cv2.findEssentialMat(cur_p, ref_p, K, cv2.RANSAC, prob, threshold_px)
    else:
        params = cv2.UsacParams()
        params.sampler = cv2.SAMPLING_PROSAC if estimator == "prosac" else cv2.SAMPLING_UNIFORM
        params.confidence = float(prob)
        params.threshold = float(threshold_px)
        params.randomGeneratorState = int(seed or 0) & 0x7FFFFFFF
        E, mask = cv2.findEssentialMat(cur_p, ref_p, K, K, None, None, params)
    if E is None or mask is None or E.shape[0] < 3:
        return None
    E = E[:3]
    _, R, t, _, _ = cv2.recoverPose(
        E, cur_p, ref_p, K, distanceThresh=float(distance_thresh), mask=mask.copy()
    )
    inl_perm = mask.ravel() > 0
    inliers = np.zeros(m, dtype=bool)
    inliers[perm] = inl_perm
    t = t.reshape(3).astype(np.float64)
    norm = np.linalg.norm(t)
    if not np.isfinite(norm) or norm < 1e-12:
        return None
    return RelativePose(R.astype(np.float64), t / norm, inliers, int(inl_perm.sum()))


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
        self.ref_frame: Any = None

    def set_reference(self, k: int, frame: Any = None) -> None:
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


def finish_result(
    tracker: Tracker,
    sequence: str,
    detector: str,
    seed: int,
    n_kp: List[int],
    n_match: List[int],
    n_inl: List[int],
    times_ms: List[float],
    updated: List[bool],
    control: Optional[Control],
    mask_pct: List[float],
) -> VOResult:
    poses = tracker.poses
    gt = tracker.gt
    r = rpe(poses, gt)
    t = np.asarray(times_ms, dtype=np.float64)
    t_stats = t[1:] if len(t) > 1 else t
    return VOResult(
        sequence=sequence,
        detector=detector,
        seed=seed,
        poses=poses,
        gt_poses=gt,
        ate_rmse_m=ate_rmse(poses, gt, align=True, with_scale=False),
        rpe_rot_deg=r.rot_deg,
        rpe_trans_dir_deg=r.trans_dir_deg,
        kp_mean=float(np.mean(n_kp)) if n_kp else 0.0,
        frame_ms_median=float(np.median(t_stats)) if len(t_stats) else 0.0,
        frame_ms_mean=float(np.mean(t_stats)) if len(t_stats) else 0.0,
        n_keypoints=np.asarray(n_kp, dtype=np.int64),
        n_matches=np.asarray(n_match, dtype=np.int64),
        n_inliers=np.asarray(n_inl, dtype=np.int64),
        frame_ms=t,
        updated=np.asarray(updated, dtype=bool),
        trajectory_length_m=trajectory_length(gt),
        control=control,
        mask_area_pct=float(np.mean(mask_pct)) if mask_pct else None,
    )


# --------------------------------------------------------------------------- correspondence level
def run_vo_on_tracks(
    tracks: np.ndarray,
    K: np.ndarray,
    gt_poses: np.ndarray,
    *,
    seed: int = 0,
    min_shift_px: float = 1.5,
    min_inliers: int = 5,
    prob: float = 0.999,
    threshold_px: float = 1.0,
    name: str = "tracks",
) -> VOResult:
    """Run the VO core on given point tracks instead of images.

    Correspondences between the reference frame and frame ``k`` are the tracks visible
    (finite) in both. Detection/matching counts are the visible / shared track counts.

    Args:
        tracks: (N, M, 2) float pixel positions of M tracks in N frames, NaN where unseen.
        K: (3, 3) intrinsics.
        gt_poses: (N, 4, 4) ground-truth camera-to-world poses (frame 0 initialises the
            estimate, centre distances give the scale).

    Returns:
        :class:`VOResult` (``frame_ms`` measures the pose step only).
    """
    tracks = np.asarray(tracks, dtype=np.float64)
    gt_poses = np.asarray(gt_poses, dtype=np.float64)
    if tracks.ndim != 3 or tracks.shape[2] != 2 or len(tracks) != len(gt_poses):
        raise ValueError(
            f"tracks must be (N, M, 2) with N = len(gt_poses) = {len(gt_poses)}, got {tracks.shape}"
        )
    tr = Tracker(K, gt_poses, seed, VOConfig(min_shift_px=min_shift_px, min_inliers=min_inliers,
                                              prob=prob, threshold_px=threshold_px))
    visible = np.isfinite(tracks).all(axis=2)
    n_kp = [int(visible[0].sum())]
    n_match, n_inl, times, upd = [0], [0], [0.0], [True]
    for k in range(1, len(tracks)):
        t0 = time.perf_counter()
        both = visible[k] & visible[tr.ref]
        inl, ok = tr.step(k, tracks[tr.ref][both], tracks[k][both])
        if ok:
            tr.set_reference(k)
        times.append((time.perf_counter() - t0) * 1e3)
        n_kp.append(int(visible[k].sum()))
        n_match.append(int(both.sum()))
        n_inl.append(inl)
        upd.append(ok)
    return finish_result(tr, name, "tracks", seed, n_kp, n_match, n_inl, times, upd, None, [])


# --------------------------------------------------------------------------- image level
def parse_control(text: Optional[str]) -> Optional[Control]:
    """Parse ``"random:0.5"`` / ``"response:0.5"`` / ``"spread:0.5"`` (None or ``""`` → None)."""
    if not text:
        return None
    kind, sep, frac = text.partition(":")
    try:
        value = float(frac)
    except ValueError:
        value = float("nan")
    if not sep or not np.isfinite(value):
        raise ValueError(f"control must look like 'random:0.5', 'response:0.5' or 'spread:0.5', got {text!r}")
    return check_control((kind.strip().lower(), value))


def check_control(control: Control) -> Control:
    kind, frac = control
    kind = str(kind).lower()
    if kind not in CONTROLS:
        raise ValueError(f"unknown control {kind!r}; choose from {CONTROLS}")
    frac = float(frac)
    if not 0.0 < frac <= 1.0:
        raise ValueError(f"control fraction must be in (0, 1], got {frac}")
    return kind, frac


def apply_control(
    keypoints: List[cv2.KeyPoint],
    descriptors: Optional[np.ndarray],
    control: Control,
    rng: np.random.Generator,
    n_bare: Optional[int] = None,
) -> Tuple[List[cv2.KeyPoint], Optional[np.ndarray]]:
    """Keep a fraction of keypoints (and their descriptor rows).

    Args:
        keypoints: N keypoints from ``detectAndCompute``.
        descriptors: (N, D) descriptors aligned with ``keypoints`` (or None).
        control: ``("random", f)`` keeps ``⌊f·N + ½⌋`` uniformly chosen keypoints (halves up,
            the rounding of :meth:`pixer_cv.policies.Spread.target`);
            ``("response", f)`` keeps the ``round(f·N)`` strongest by ``response``;
            ``("spread", f)`` keeps ``round(f·N)`` ranked by ``response`` and spread over a
            32-px grid (:func:`pixer_cv.policies.spread_select`).
        rng: generator for the random control.
        n_bare: when ``keypoints`` are over-detected candidates
            (:class:`pixer_cv.overdetect.CandidateDetector`), the bare detector's count: the
            fraction is of it (``round(f·n_bare)`` of the candidates are kept), so a control
            draws from the same candidates as PIXER and returns the same count.

    Returns:
        The kept keypoints and descriptor rows, in their original order.
    """
    kind, frac = check_control(control)
    n = len(keypoints)
    n_keep = int(math.floor(frac * (n if n_bare is None else int(n_bare)) + 0.5))  # halves up, as Spread
    if n == 0 or n_keep >= n:
        return list(keypoints), descriptors
    pts = cv2.KeyPoint_convert(list(keypoints)).reshape(-1, 2).astype(np.float64)
    resp = np.asarray([kp.response for kp in keypoints], dtype=np.float64)
    idx = select(kind, pts, resp, n_keep, rng)
    kept = [keypoints[i] for i in idx]
    return kept, (descriptors[idx] if descriptors is not None else None)


def mask_area_pct(detector: Any) -> Optional[float]:
    recorded = getattr(detector, "mask_area_pct", None)  # a replayed detector
    if recorded is not None:
        return float(recorded)
    from .replay import featureness_area_pct

    return featureness_area_pct(detector)


def _in_mask(mask: Optional[np.ndarray], pts: np.ndarray) -> np.ndarray:
    if mask is None:
        return np.ones(len(pts), dtype=bool)
    rows, cols = pixel_index(pts, mask.shape[:2])  # the package's pixel-centre rule
    return mask[rows, cols] > 0


MatchCache = Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray, float]]
"""(reference frame, current frame) → (query indices, train indices, matching ms)."""


@dataclass
class FrameFeatures:
    """One frame's detections as the matching front-end uses them.

    Attributes:
        index: frame index.
        points: (N, 2) float64 keypoint positions.
        descriptors: (N, D) descriptors, or None when the frame has no keypoint.
        keep_mask: the ``keep_mask_fn`` mask of the frame (or None).
        score: (N,) float64 S = P·(1 − U) for ``order="featureness"`` (else empty).
    """

    index: int
    points: np.ndarray
    descriptors: Optional[np.ndarray]
    keep_mask: Optional[np.ndarray] = None
    score: np.ndarray = field(default_factory=lambda: np.zeros(0))


def detect_frame(detector: Any, image: np.ndarray) -> Tuple[List[cv2.KeyPoint], Optional[np.ndarray], float]:
    """``detector.detectAndCompute(image, None)`` → (keypoints, descriptors, cost in ms).

    The cost is the measured time, or — for a detector that reports its own (a replay of a
    recording, :class:`pixer_cv.eval.replay.ReplayDetector`) — the recorded one.
    """
    t0 = time.perf_counter()
    kps, des = detector.detectAndCompute(image, None)
    return (list(kps) if kps is not None else []), des, charged_ms(detector, t0)


def charged_ms(detector: Any, t0: float) -> float:
    """The cost of the detector call that started at ``t0`` (``time.perf_counter``): measured,
    or the recorded time for a detector that reports its own (``reported_cost_ms()``: replays
    and memos of recorded detections)."""
    reported = getattr(detector, "reported_cost_ms", None)
    return float(reported()) if callable(reported) else (time.perf_counter() - t0) * 1e3


def correspondences(cur: FrameFeatures, ref: FrameFeatures, matcher: Any, config: VOConfig,
                    match_cache: Optional["MatchCache"]) -> Tuple[np.ndarray, np.ndarray, float]:
    """Matched (reference points, current points), each (M, 2) float64, and the matching cost
    in ms charged for a cached pair (0 when matched now: the caller's clock measures it)."""
    empty = np.zeros((0, 2))
    if cur.descriptors is None or ref.descriptors is None or len(ref.descriptors) < 2:
        return empty, empty, 0.0
    key = (ref.index, cur.index)
    cached_ms = 0.0
    if match_cache is not None and key in match_cache:
        qi, ti, cached_ms = match_cache[key]
    else:
        t_m = time.perf_counter()
        if config.matcher == "crosscheck":
            qi, ti = crosscheck_best_n(cur.descriptors, ref.descriptors, config.norm, config.best_n)
        else:
            qi, ti = ratio_test_match(matcher, cur.descriptors, ref.descriptors, config.ratio,
                                      config.order, cur.score, ref.score)
        if match_cache is not None:
            match_cache[key] = (qi, ti, (time.perf_counter() - t_m) * 1e3)
    if not len(qi):
        return empty, empty, cached_ms
    p_cur, p_ref = cur.points[qi], ref.points[ti]
    if cur.keep_mask is not None or ref.keep_mask is not None:
        sel = _in_mask(cur.keep_mask, p_cur) & _in_mask(ref.keep_mask, p_ref)
        p_cur, p_ref = p_cur[sel], p_ref[sel]
    return p_ref, p_cur, cached_ms


def run_vo(
    sequence: Any,
    detector: Any,
    config: Optional[VOConfig] = None,
    *,
    seed: int = 0,
    control: Optional[Control] = None,
    keep_mask_fn: Optional[KeepMaskFn] = None,
    max_frames: Optional[int] = None,
    progress: Optional[Callable[[int], Any]] = None,
    match_cache: Optional[MatchCache] = None,
    **options: Any,
) -> VOResult:
    """Frame-to-frame monocular VO of ``sequence`` with ``detector``.

    Args:
        sequence: a :class:`pixer_cv.data.sequences.Sequence` (or a path for
            :func:`~pixer_cv.data.sequences.load_sequence`).
        detector: object with ``detectAndCompute(image, mask)`` and ``defaultNorm()``.
        config: :class:`VOConfig` (matcher ratio, skip rule, RANSAC settings, estimator,
            order); ``**options`` replace single fields of it (``estimator="usac"``).
        seed: seeds RANSAC (see module docstring) and the random control.
        control: optional equal-count control (``("random"|"response"|"spread", fraction)``),
            applied after ``detectAndCompute``.
        keep_mask_fn: optional ``fn(frame_index, image) -> (H, W) mask`` (non-zero keeps);
            matches are kept only where the current point lies in the current frame's mask
            and the reference point in the reference frame's mask (the paper's variant of
            filtering correspondences, not keypoints, before RANSAC). Its time is counted.
        max_frames: use only the first frames.
        progress: called with 1 after every frame (e.g. ``tqdm.update``).
        match_cache: a dict shared by runs that see the same keypoints and descriptors per
            frame (e.g. the seeds of one replayed detector; not the random control, which
            sub-samples per seed): the correspondences of (reference, current) frame pairs
            are computed once and replayed, and each replay is charged the recorded matching
            time. Exact: matching is deterministic.

    Returns:
        :class:`VOResult`.
    """
    config = (config or VOConfig()).with_options(**options)
    config = config.with_options(norm=int(detector.defaultNorm()))
    if config.order == "featureness" and not callable(getattr(detector, "keypoint_featureness", None)):
        raise ValueError("order='featureness' needs a pixer_cv.wrap(...) detector "
                         "(it reads per-keypoint P and U from it)")
    if not hasattr(sequence, "image"):
        from ..data.sequences import load_sequence

        sequence = load_sequence(sequence)
    if max_frames is not None:
        sequence = sequence.head(max_frames)
    if control is not None:
        control = check_control(control)
    n = len(sequence)
    if n < 1:
        raise ValueError("empty sequence")
    matcher = cv2.BFMatcher(int(detector.defaultNorm()), crossCheck=False)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5EED]))
    tr = Tracker(sequence.K, sequence.poses, seed, config)
    short = 0

    n_kp: List[int] = []
    n_match: List[int] = []
    n_inl: List[int] = []
    times: List[float] = []
    upd: List[bool] = []
    mask_pct: List[float] = []

    for k in range(n):
        image = sequence.image(k)
        t0 = time.perf_counter()
        kps, des, det_ms = detect_frame(detector, image)
        t_det = time.perf_counter()
        if control is not None:
            kps, des = apply_control(kps, des, control, rng, getattr(detector, "last_n_bare", None))
        pct = mask_area_pct(detector)
        if pct is not None:
            mask_pct.append(pct)
        frame = FrameFeatures(k, np.zeros((0, 2)), None,
                              keep_mask_fn(k, image) if keep_mask_fn is not None else None)
        if des is not None and kps:
            frame.points = cv2.KeyPoint_convert(kps).reshape(-1, 2).astype(np.float64)
            frame.descriptors = des
        if config.order == "featureness" and len(frame.points):
            p_at, u_at = detector.keypoint_featureness(kps)
            frame.score = (p_at * (1.0 - u_at)).astype(np.float64)
        m_count, inl, ok, cached_ms = 0, 0, k == 0, 0.0
        if k > 0:
            p_ref, p_cur, cached_ms = correspondences(frame, tr.ref_frame, matcher, config, match_cache)
            m_count = len(p_cur)
            short += int(config.best_n > 0 and m_count < config.best_n)
            inl, ok = tr.step(k, p_ref, p_cur)
        # a frame becomes the reference when its pose was estimated, or when the reference
        # has nothing to match against
        if k == 0 or ok or tr.ref_frame.descriptors is None:
            tr.set_reference(k, frame)
        elapsed_ms = (time.perf_counter() - t0) * 1e3 - (t_det - t0) * 1e3 + det_ms + cached_ms
        times.append(elapsed_ms)
        n_kp.append(len(kps))
        n_match.append(m_count)
        n_inl.append(inl)
        upd.append(ok)
        if progress is not None:
            progress(1)

    res = finish_result(
        tr, sequence.name, detector_name(detector), seed, n_kp, n_match, n_inl, times, upd,
        control, mask_pct,
    )
    if config.best_n > 0:
        res.extra["short_frames"] = short
    return res
