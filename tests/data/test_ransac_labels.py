"""RANSAC utility labels (issue #28): exact labels on synthetic two-view geometry, offsets from
the footage's motion, and clear refusals of short or static footage."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.ransac_labels import (FootageError, RansacLabelConfig, choose_offsets, detect,
                                          fit_inliers, label_footage)

K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])


def _pose(k):
    """Camera-to-world of frame k (may be fractional): moving right, turning slightly."""
    a = 0.02 * k
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return R, np.array([0.3 * k, 0.05 * k, 0.1 * k])


def _project(X, k):
    R, c = _pose(k)
    Xc = (X - c) @ R  # world → camera: R^T (X − c)
    uv = (Xc @ K.T)
    return uv[:, :2] / uv[:, 2:]


def _fundamental(i, j):
    Ri, ci = _pose(i)
    Rj, cj = _pose(j)
    R = Rj.T @ Ri  # camera i → camera j
    t = Rj.T @ (ci - cj)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    Kinv = np.linalg.inv(K)
    return Kinv.T @ tx @ R @ Kinv


class _Scripted:
    """A detector whose keypoints/descriptors per frame are given (frame = image[0, 0])."""

    def __init__(self, frames):
        self.frames = frames

    def detectAndCompute(self, image, mask):
        pts, des = self.frames[int(image[0, 0])]
        return [cv2.KeyPoint(float(x), float(y), 7.0, -1, 1.0) for x, y in pts], des

    def defaultNorm(self):
        return cv2.NORM_HAMMING


class _Footage:
    def __init__(self, n, K=K):
        self.K = K
        self.n = n

    def __len__(self):
        return self.n

    def image(self, k):
        im = np.zeros((240, 320), np.uint8)
        im[0, 0] = k
        return im


def _scene(n_frames=3, n_points=60, bad=10, seed=0, speed=1.0):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-2, 4, n_points), rng.uniform(-1.5, 1.5, n_points),
                         rng.uniform(5, 12, n_points)])
    des = rng.integers(0, 256, (n_points + 5, 32), dtype=np.uint8)
    frames = {}
    for k in range(n_frames):
        pts = _project(X, k * speed)
        if k == 1:  # the first `bad` points sit 8 px off their epipolar lines in frame 1
            l = (_fundamental(0, 1) @ np.column_stack([_project(X, 0), np.ones(n_points)]).T).T
            normal = l[:, :2] / np.linalg.norm(l[:, :2], axis=1, keepdims=True)
            pts[:bad] += 8.0 * normal[:bad]
        d = des[:n_points]
        if k == 0:  # five keypoints nobody else sees
            pts = np.vstack([pts, rng.uniform(0, 300, (5, 2))])
            d = des
        frames[k] = (pts, d)
    return frames


def test_fit_inliers_separates_points_off_the_epipolar_geometry():
    frames = _scene()
    p, q = frames[0][0][:60], frames[1][0]
    inl = fit_inliers(p, q, K, RansacLabelConfig(), seed=0)
    assert inl is not None and np.flatnonzero(~inl).tolist() == list(range(10))
    inl_f = fit_inliers(p, q, None, RansacLabelConfig(), seed=0)  # no intrinsics: F
    assert inl_f is not None and not inl_f[:10].any() and inl_f[10:].all()
    assert fit_inliers(p[:10], q[:10], K, RansacLabelConfig(), seed=0) is None  # < min_inliers


def test_labels_are_exact_on_synthetic_geometry_and_never_need_a_pose():
    frames = _scene()
    cfg = RansacLabelConfig(offsets=(1, 2), min_frames=3)
    out, info = label_footage(_Footage(3), _Scripted(frames), cfg)
    assert [f.frame for f in out] == [0, 1]
    lab0 = out[0].labels
    # offset 1 (frame 1): the 10 displaced points and the 5 unseen ones are 0, the rest 1
    assert lab0[:10, 0].tolist() == [0] * 10 and lab0[10:60, 0].tolist() == [1] * 50
    assert lab0[60:, 0].tolist() == [0] * 5
    # offset 2 (frame 2, undisplaced): every seen point is an inlier
    assert lab0[:60, 1].tolist() == [1] * 60 and lab0[60:, 1].tolist() == [0] * 5
    # frame 1 has no frame 3: its offset-2 column has no verdict
    assert out[1].partners.tolist() == [2, -1] and (out[1].labels[:, 1] == -1).all()
    assert out[1].labels[:10, 0].tolist() == [0] * 10 and out[1].labels[10:, 0].tolist() == [1] * 50
    assert info["offsets"] == [1, 2] and info["geometry"].startswith("essential")


def test_offsets_follow_the_motion():
    frames = _scene(n_frames=40, bad=0, speed=0.2)
    flows = {g: np.median(np.linalg.norm(frames[0][0][:60] - frames[g][0], axis=1)) for g in (1, 2, 3)}
    assert flows[1] < 10 < flows[3]  # the synthetic camera needs a few frames for 10 px
    cfg = RansacLabelConfig(flow_px=(10.0, 30.0), probe_frames=4)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    det = _Scripted(frames)
    offsets, measured = choose_offsets(40, lambda k: detect(det, _Footage(40).image(k)), matcher, K, cfg)
    first = min(g for g, v in measured.items() if v >= 10)
    assert offsets[0] == first and len(offsets) == 2 and offsets[1] > offsets[0]
    assert offsets[1] <= 3 * offsets[0] or measured[offsets[1]] >= 30


def test_short_or_static_footage_is_refused_with_what_was_measured(kitti_frame):
    orb = cv2.ORB_create(500)

    class Still:
        K = None

        def __init__(self, n):
            self.n = n

        def __len__(self):
            return self.n

        def image(self, k):
            return kitti_frame

    with pytest.raises(FootageError, match="too short"):
        label_footage(Still(10), orb)
    with pytest.raises(FootageError, match=r"too static.*gap 1: 0\.0 px"):
        label_footage(Still(25), orb, RansacLabelConfig(max_gap=4, probe_frames=2))


def test_bad_settings_are_refused():
    for kwargs in ({"offsets": (0,)}, {"flow_px": ()}, {"ratio": 1.5}, {"threshold_px": 0},
                   {"confidence": 1.0}, {"stride": 0}, {"max_ratio": 0}):
        with pytest.raises(ValueError):
            RansacLabelConfig(**kwargs)
