"""Trajectory metrics: Umeyama alignment, ATE RMSE, RPE, trajectory length.

Own implementation (Umeyama, "Least-squares estimation of transformation parameters
between two point patterns", TPAMI 1991); no dependency on evo.
Poses are (N, 4, 4) float64 camera-to-world matrices throughout.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np


def _positions(traj: np.ndarray) -> np.ndarray:
    traj = np.asarray(traj, dtype=np.float64)
    if traj.ndim == 3 and traj.shape[1:] == (4, 4):
        return traj[:, :3, 3]
    if traj.ndim == 2 and traj.shape[1] == 3:
        return traj
    raise ValueError(f"expected (N, 4, 4) poses or (N, 3) positions, got shape {traj.shape}")


def umeyama_alignment(
    src: np.ndarray, dst: np.ndarray, with_scale: bool = False
) -> Tuple[np.ndarray, np.ndarray, float]:
    """Least-squares similarity/rigid transform with ``dst ≈ s · R · src + t``.

    Args:
        src: (N, 3) float points.
        dst: (N, 3) float points, corresponding to ``src``.
        with_scale: estimate the scale ``s`` (Sim(3)); otherwise ``s = 1`` (SE(3)).

    Returns:
        ``(R, t, s)``: (3, 3) float64 rotation (det +1), (3,) float64 translation, float scale.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ValueError(f"src and dst must both be (N, 3), got {src.shape} and {dst.shape}")
    n = len(src)
    if n == 0:
        raise ValueError("cannot align empty point sets")
    mu_s = src.mean(axis=0)
    mu_d = dst.mean(axis=0)
    xs = src - mu_s
    xd = dst - mu_d
    cov = xd.T @ xs / n
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    if with_scale:
        var_s = (xs**2).sum() / n
        s = float(np.trace(np.diag(D) @ S) / var_s) if var_s > 0 else 1.0
    else:
        s = 1.0
    t = mu_d - s * R @ mu_s
    return R, t, s


def align_trajectory(
    est: np.ndarray, gt: np.ndarray, with_scale: bool = False
) -> np.ndarray:
    """``est`` poses mapped into the ``gt`` world frame by Umeyama on the camera centres.

    Args:
        est: (N, 4, 4) estimated camera-to-world poses.
        gt: (N, 4, 4) ground-truth camera-to-world poses.
        with_scale: Sim(3) instead of SE(3) alignment (the rotation part of the poses is
            rotated, translations are scaled).

    Returns:
        (N, 4, 4) float64 aligned poses.
    """
    est = np.asarray(est, dtype=np.float64)
    R, t, s = umeyama_alignment(_positions(est), _positions(gt), with_scale)
    out = est.copy()
    out[:, :3, :3] = R @ est[:, :3, :3]
    out[:, :3, 3] = s * est[:, :3, 3] @ R.T + t
    return out


def ate_rmse(
    est: np.ndarray, gt: np.ndarray, align: bool = True, with_scale: bool = False
) -> float:
    """Absolute trajectory error: RMSE of camera-centre distances after alignment.

    Args:
        est: (N, 4, 4) poses or (N, 3) positions.
        gt: same shape as ``est``.
        align: Umeyama-align ``est`` to ``gt`` first (SE(3), or Sim(3) with ``with_scale``).

    Returns:
        RMSE in the units of ``gt`` (metres).
    """
    p_est = _positions(est)
    p_gt = _positions(gt)
    if p_est.shape != p_gt.shape:
        raise ValueError(f"est and gt differ in shape: {p_est.shape} vs {p_gt.shape}")
    if align:
        R, t, s = umeyama_alignment(p_est, p_gt, with_scale)
        p_est = s * p_est @ R.T + t
    return float(np.sqrt(np.mean(np.sum((p_est - p_gt) ** 2, axis=1))))


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation(s) nearest (Frobenius) to (3, 3) or (N, 3, 3) matrices: ``U · diag(1, 1,
    det(U Vᵀ)) · Vᵀ`` of their SVD. Ground truth stored with 9 digits (KITTI) has rotations
    ~2e-7 off orthonormal, which the trace formula turns into ~0.005° at 0.2° angles."""
    R = np.asarray(R, dtype=np.float64)
    U, _, Vt = np.linalg.svd(R)
    D = np.ones(R.shape[:-1])
    D[..., -1] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angle(s) in degrees of (3, 3) or (N, 3, 3) matrices: of the nearest rotation,
    as ``atan2(|vee(R − Rᵀ)| / 2, (tr R − 1) / 2)`` (well conditioned at small and large angles;
    evo's ``so3_log_angle`` agrees to ~1e-12, tests/eval/test_evo_agreement.py)."""
    Q = nearest_rotation(R)
    tr = np.trace(Q, axis1=-2, axis2=-1)
    v = np.stack([Q[..., 2, 1] - Q[..., 1, 2], Q[..., 0, 2] - Q[..., 2, 0], Q[..., 1, 0] - Q[..., 0, 1]], axis=-1)
    return np.degrees(np.arctan2(np.linalg.norm(v, axis=-1) / 2.0, (tr - 1.0) / 2.0))


def se3_inverse(T: np.ndarray) -> np.ndarray:
    """``[Rᵀ | −Rᵀ t]`` of (4, 4) or (N, 4, 4) poses (the SE(3) inverse, as evo takes it; a
    general matrix inverse differs where stored rotations are not exactly orthonormal)."""
    T = np.asarray(T, dtype=np.float64)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def _relative(poses: np.ndarray, delta: int) -> np.ndarray:
    return se3_inverse(poses[:-delta]) @ poses[delta:]


@dataclass
class RPEResult:
    """Relative pose error summary.

    Attributes:
        rot_deg: mean rotation error of the frame-to-frame motion, degrees.
        trans_dir_deg: mean angle between estimated and true translation directions,
            degrees, over pairs with non-negligible motion (NaN when there are none).
        n_pairs: pairs used for ``rot_deg``.
        n_dir_pairs: pairs used for ``trans_dir_deg``.
    """

    rot_deg: float
    trans_dir_deg: float
    n_pairs: int
    n_dir_pairs: int


def rpe(
    est: np.ndarray,
    gt: np.ndarray,
    delta: int = 1,
    min_motion: Optional[float] = None,
) -> RPEResult:
    """Relative pose error between frames ``i`` and ``i + delta``.

    Rotation error is the angle of ``inv(ΔR_gt) · ΔR_est``. The translation-direction error
    is the angle between the relative translations (expressed in frame ``i``), counted only
    where the ground-truth motion exceeds ``min_motion`` and the estimate moved at all (a
    frame whose update VO skipped has no direction).

    Args:
        est: (N, 4, 4) estimated camera-to-world poses.
        gt: (N, 4, 4) ground-truth camera-to-world poses.
        delta: frame offset.
        min_motion: smallest ground-truth step counted for the direction error; default
            10 % of the median ground-truth step.

    Returns:
        :class:`RPEResult`.
    """
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if est.shape != gt.shape or est.ndim != 3 or est.shape[1:] != (4, 4):
        raise ValueError(f"est and gt must both be (N, 4, 4), got {est.shape} and {gt.shape}")
    if len(est) <= delta:
        return RPEResult(float("nan"), float("nan"), 0, 0)
    rel_e = _relative(est, delta)
    rel_g = _relative(gt, delta)
    err_R = np.swapaxes(rel_g[:, :3, :3], 1, 2) @ rel_e[:, :3, :3]
    rot = rotation_angle_deg(err_R)
    t_e = rel_e[:, :3, 3]
    t_g = rel_g[:, :3, 3]
    n_e = np.linalg.norm(t_e, axis=1)
    n_g = np.linalg.norm(t_g, axis=1)
    if min_motion is None:
        min_motion = 0.1 * float(np.median(n_g))
    valid = (n_g > max(min_motion, 1e-12)) & (n_e > 1e-12)
    if valid.any():
        cosang = np.sum(t_e[valid] * t_g[valid], axis=1) / (n_e[valid] * n_g[valid])
        direction = float(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))).mean())
    else:
        direction = float("nan")
    return RPEResult(float(rot.mean()), direction, len(rot), int(valid.sum()))


def trajectory_length(traj: np.ndarray) -> float:
    """Sum of camera-centre step lengths of (N, 4, 4) poses or (N, 3) positions."""
    p = _positions(traj)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
