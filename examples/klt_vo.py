"""KLT-tracking monocular VO in plain OpenCV — the one-line change to PIXER.

    python examples/klt_vo.py [SEQ_DIR]     # default: the bundled KITTI 00 sample

A classic tracking front-end: FAST corners, pyramidal Lucas–Kanade (21×21, 3 levels),
re-detect when fewer than 1500 tracks survive, essential matrix (RANSAC, 1 px) +
recoverPose with every inlier voting (:data:`FAR`), scale from the ground truth. Run once
with the bare detector and once with the line marked ``<-- the one line`` swapped for
``pixer_cv.wrap(...)``; prints ATE and keypoint counts of both.
"""
from __future__ import annotations

import sys
from typing import Any, Dict, Optional

import cv2
import numpy as np

from _sample import grey, sequence

MIN_TRACKS = 1500
LK = dict(winSize=(21, 21), maxLevel=3,
          criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
FAR = 1e9
"""recoverPose's cheirality depth limit, in baselines. The overload without it uses 50: a point
farther away does not vote, and when none does (a slow car, a short step) OpenCV returns the
first of the four decompositions — often the rotation turned by 180°. 1e9: every inlier votes."""


def relative_motion(p_cur: np.ndarray, p_ref: np.ndarray, K: np.ndarray) -> Optional[tuple]:
    """(R, t, inlier mask) with ``X_ref = R · X_cur + t`` (t of unit length) from matched pixel
    points of the current and the reference frame; None without an essential matrix."""
    E, inl = cv2.findEssentialMat(p_cur, p_ref, K, cv2.RANSAC, 0.999, 1.0)
    if E is None or E.shape != (3, 3):
        return None
    _, R, t, _, _ = cv2.recoverPose(E, p_cur, p_ref, K, distanceThresh=FAR, mask=inl.copy())
    return R, t, inl


def run(detector: Any, path: Optional[str] = None) -> Dict[str, float]:
    images, K, gt = sequence(path)
    detect = lambda img: cv2.KeyPoint_convert(detector.detect(img, None)).reshape(-1, 1, 2)  # noqa: E731
    prev = grey(images[0])
    pts = detect(prev)
    counts = [len(pts)]
    pose = gt[0].copy()
    est = [pose.copy()]
    for k in range(1, len(images)):
        cur = grey(images[k])
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev, cur, pts, None, **LK)
        ok = status.ravel() == 1
        p0, p1 = pts[ok].reshape(-1, 2), nxt[ok].reshape(-1, 2)
        motion = relative_motion(p1, p0, K)
        if motion is not None:
            R, t, _ = motion
            scale = np.linalg.norm(gt[k, :3, 3] - gt[k - 1, :3, 3])
            step = np.eye(4)
            step[:3, :3], step[:3, 3] = R, scale * t.ravel()
            pose = pose @ step
        est.append(pose.copy())
        prev, pts = cur, p1.reshape(-1, 1, 2).astype(np.float32)
        if len(pts) < MIN_TRACKS:
            pts = detect(cur)
            counts.append(len(pts))
    from pixer_cv.eval.metrics import ate_rmse

    return {"ate_m": ate_rmse(np.asarray(est), gt, align=True, with_scale=False),
            "keypoints_per_detection": float(np.mean(counts)), "detections": len(counts)}


def main(path: Optional[str] = None) -> Dict[str, Dict[str, float]]:
    import pixer_cv

    out = {}
    for name in ("bare", "wrapped"):
        detector = cv2.FastFeatureDetector_create(25)          # your code, as it was
        if name == "wrapped":
            detector = pixer_cv.wrap(detector)                 # <-- the one line
        out[name] = r = run(detector, path)
        print(f"{name:6s} ATE {r['ate_m']:.3f} m | {r['keypoints_per_detection']:.0f} keypoints "
              f"per detection, {r['detections']} detections")
    return out


if __name__ == "__main__":
    main(*sys.argv[1:2])
