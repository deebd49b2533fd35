"""Two-view relative pose with the ratio test in plain OpenCV — the one-line change to PIXER.

    python examples/two_view.py [SEQ_DIR] [GAP]     # default: bundled sample, frames 0 and 5

ORB, brute-force kNN with Lowe's ratio test (0.8), essential matrix (RANSAC, 1 px),
recoverPose with every inlier voting (:data:`FAR`); prints the matches, RANSAC inliers,
inlier ratio and the rotation error against the ground truth, with the bare detector and
with it wrapped.
"""
from __future__ import annotations

import sys
from typing import Any, Dict, Optional

import cv2
import numpy as np

from _sample import grey, sequence

FAR = 1e9
"""recoverPose's cheirality depth limit, in baselines. The overload without it uses 50: a point
farther away does not vote, and when none does (a short baseline) OpenCV returns the first of
the four decompositions — often the rotation turned by 180°. 1e9: every inlier votes."""


def relative_motion(p_cur: np.ndarray, p_ref: np.ndarray, K: np.ndarray) -> Optional[tuple]:
    """(R, t, RANSAC inlier mask) with ``X_ref = R · X_cur + t`` (t of unit length) from matched
    pixel points of the current and the reference frame; None without an essential matrix."""
    E, inl = cv2.findEssentialMat(p_cur, p_ref, K, cv2.RANSAC, 0.999, 1.0)
    if E is None or E.shape != (3, 3):
        return None
    # recoverPose zeroes the mask entries failing cheirality: give it a copy, keep RANSAC's
    _, R, t, _, _ = cv2.recoverPose(E, p_cur, p_ref, K, distanceThresh=FAR, mask=inl.copy())
    return R, t, inl


def relative_pose(detector: Any, img0: np.ndarray, img1: np.ndarray, K: np.ndarray) -> Dict[str, Any]:
    kp0, des0 = detector.detectAndCompute(img0, None)
    kp1, des1 = detector.detectAndCompute(img1, None)
    matcher = cv2.BFMatcher(detector.defaultNorm())
    good = [m for m, n in (p for p in matcher.knnMatch(des1, des0, k=2) if len(p) == 2)
            if m.distance < 0.8 * n.distance]
    p1 = cv2.KeyPoint_convert([kp1[m.queryIdx] for m in good])
    p0 = cv2.KeyPoint_convert([kp0[m.trainIdx] for m in good])
    R, t, mask = relative_motion(p1, p0, K)
    inliers = int((mask > 0).sum())
    return {"keypoints": len(kp1), "matches": len(good), "inliers": inliers,
            "inlier_ratio": inliers / max(len(good), 1), "R": R}


def main(path: Optional[str] = None, gap: int = 5) -> Dict[str, Dict[str, Any]]:
    import pixer_cv

    images, K, gt = sequence(path)
    img0, img1 = grey(images[0]), grey(images[int(gap)])
    R_gt = (np.linalg.inv(gt[0]) @ gt[int(gap)])[:3, :3]   # pose of frame GAP in frame 0
    out = {}
    for name in ("bare", "wrapped"):
        orb = cv2.ORB_create(2000)                             # your code, as it was
        if name == "wrapped":
            orb = pixer_cv.wrap(orb)                           # <-- the one line
        r = relative_pose(orb, img0, img1, K)
        cos = (np.trace(r.pop("R").T @ R_gt) - 1) / 2
        r["rot_err_deg"] = float(np.degrees(np.arccos(np.clip(cos, -1, 1))))
        out[name] = r
        print(f"{name:6s} {r['keypoints']} keypoints, {r['matches']} matches, {r['inliers']} inliers "
              f"({100 * r['inlier_ratio']:.1f} %), rotation error {r['rot_err_deg']:.3f} deg")
    return out


if __name__ == "__main__":
    main(*sys.argv[1:2], *(int(a) for a in sys.argv[2:3]))
