"""One VO baseline variant on KITTI 00 (frames 0-199), to explain gaps to reference numbers.

    OMP_NUM_THREADS=1 python experiments/baseline_variants.py DETECTOR VARIANT   # prints one JSON line

DETECTOR: a pixer_cv feature type, or GFTT_pyslam (block size 5) / GFTT_default (OpenCV defaults).
VARIANT: base (seeds 0-2 shuffled, as before this change), noshuffle (OpenCV order, one run),
dist50 (recoverPose depth limit 50), prevcur (E estimated ref->cur and inverted), usac (USAC_DEFAULT).
Results: results/baseline_investigation.md. Written for the pre-change seed rule; "base" shuffles
every seed, "noshuffle" is what seed 0 now does.
"""
import sys, json
import numpy as np, cv2
from pixer_cv.data.sequences import load_sequence
from pixer_cv.eval import vo as V
from pixer_cv import features as F

seq = load_sequence("../shared/data/kitti_00_first200")
det_name = sys.argv[1]
variant = sys.argv[2]
seeds = [0, 1, 2]
orig = V.estimate_relative_pose

def make_det():
    if det_name == "GFTT_pyslam":
        return F.DetectWithDescribe(cv2.GFTTDetector_create(maxCorners=2000, qualityLevel=0.01, minDistance=3, blockSize=5), cv2.ORB_create(2000), "g")
    if det_name == "GFTT_default":
        return F.DetectWithDescribe(cv2.GFTTDetector_create(maxCorners=2000), cv2.ORB_create(2000), "g")
    return F.create(det_name)

if variant == "noshuffle":
    def est(a, b, K, seed=0, **kw):
        return orig(a, b, K, seed=None, **kw)
    V.estimate_relative_pose = est
    seeds = [0]
elif variant == "dist50":
    def est(a, b, K, seed=0, **kw):
        kw["distance_thresh"] = 50.0
        return orig(a, b, K, seed=seed, **kw)
    V.estimate_relative_pose = est
elif variant == "prevcur":
    # essential matrix estimated as (ref, cur) and pose inverted
    def est(pts_ref, pts_cur, K, seed=0, prob=0.999, threshold_px=1.0, distance_thresh=1e9):
        m = len(pts_ref)
        if m < 5: return None
        perm = np.random.default_rng(seed).permutation(m) if seed is not None else np.arange(m)
        r = np.ascontiguousarray(pts_ref[perm], np.float64); c = np.ascontiguousarray(pts_cur[perm], np.float64)
        E, mask = cv2.findEssentialMat(r, c, K, cv2.RANSAC, prob, threshold_px)
        if E is None or E.shape[0] < 3: return None
        _, R, t, _, _ = cv2.recoverPose(E[:3], r, c, K, distanceThresh=1e9, mask=mask.copy())
        # X_cur = R X_ref + t  => X_ref = R^T X_cur - R^T t
        Rc = R.T; tc = (-R.T @ t).ravel(); tc /= np.linalg.norm(tc)
        inl = np.zeros(m, bool); inl[perm] = mask.ravel() > 0
        return V.RelativePose(Rc, tc, inl, int(inl.sum()))
    V.estimate_relative_pose = est
elif variant == "usac":
    def est(pts_ref, pts_cur, K, seed=0, prob=0.999, threshold_px=1.0, distance_thresh=1e9):
        m = len(pts_ref)
        if m < 5: return None
        c = np.ascontiguousarray(pts_cur, np.float64); r = np.ascontiguousarray(pts_ref, np.float64)
        E, mask = cv2.findEssentialMat(c, r, K, cv2.USAC_DEFAULT, prob, threshold_px)
        if E is None or E.shape[0] < 3: return None
        _, R, t, _, _ = cv2.recoverPose(E[:3], c, r, K, distanceThresh=1e9, mask=mask.copy())
        t = t.ravel(); t /= np.linalg.norm(t)
        inl = mask.ravel() > 0
        return V.RelativePose(R, t, inl, int(inl.sum()))
    V.estimate_relative_pose = est
    seeds = [0]

res = []
for s in seeds:
    r = V.run_vo(seq, make_det(), seed=s)
    res.append(r.ate_rmse_m)
print(json.dumps({"det": det_name, "variant": variant, "ate": res, "median": float(np.median(res)), "kp": r.kp_mean, "inl": float(np.mean(r.n_inliers[1:])), "ms": r.frame_ms_median}), flush=True)
