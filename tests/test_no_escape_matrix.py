"""No returned keypoint escapes the user mask (nor F, for area policies), for every policy level
× user mask × mode, with cv2 detectors and with a detector that ignores its mask (issue #23).

The pixel of keypoint (x, y) is (row, col) = (floor(y + 0.5), floor(x + 0.5)), computed here.
The ramp test double gives P = col/(W − 1), U = row/(H − 1) (float32 ``np.linspace`` values).
"""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.policies import AreaKeep, Fixed, Spread


class MaskIgnoringDetector:
    """Returns the same grid of keypoints whatever mask it is given (like a user's detector
    that forgets the mask): every 8 px, at half-pixel positions x = 8i + 3.5, y = 8j + 4.5 (where
    floor(v + 0.5) and round-half-even disagree on y), responses varying; descriptor row k holds
    k in its first two bytes."""

    def __init__(self, shape):
        h, w = shape
        self.points = [(8 * i + 3.5, 8 * j + 4.5) for j in range((h - 5) // 8) for i in range((w - 4) // 8)]
        self.calls = 0

    def _kps(self):
        return tuple(cv2.KeyPoint(x, y, 7.0, -1, float((17 * k) % 101 + 1), 0, k)
                     for k, (x, y) in enumerate(self.points))

    def detect(self, image, mask=None):
        self.calls += 1
        return self._kps()

    def detectAndCompute(self, image, mask, descriptors=None, useProvidedKeypoints=False):
        self.calls += 1
        kps = self._kps()
        des = np.zeros((len(kps), 32), np.uint8)
        des[:, 0] = np.arange(len(kps)) % 256
        des[:, 1] = np.arange(len(kps)) // 256
        return kps, des

    def defaultNorm(self):
        return cv2.NORM_HAMMING

    def getDefaultName(self):
        return "MaskIgnoring"


def _pixels(kps, shape):
    rows = np.array([min(max(math.floor(k.pt[1] + 0.5), 0), shape[0] - 1) for k in kps], int)
    cols = np.array([min(max(math.floor(k.pt[0] + 0.5), 0), shape[1] - 1) for k in kps], int)
    return rows, cols


@pytest.fixture(scope="module")
def image(kitti_frame):
    return np.ascontiguousarray(kitti_frame[:, 300:940])  # 376 × 640 of a real frame


def _user_mask(shape):
    """Asymmetric partial mask: rows < 3/4·H and cols ≥ W/5, minus a 40 × 60 hole."""
    h, w = shape
    m = np.zeros((h, w), np.uint8)
    m[: h * 3 // 4, w // 5:] = 255
    m[100:140, 300:360] = 0
    return m


DETECTORS = {
    "ORB": lambda shape: cv2.ORB_create(500),
    "FAST": lambda shape: cv2.FastFeatureDetector_create(30),
    "ignores-mask": MaskIgnoringDetector,
}
LEVER_MOVED = {"ORB": lambda: cv2.ORB_create(1000), "FAST": lambda: cv2.FastFeatureDetector_create(15)}
POLICIES = {
    "fixed": lambda: Fixed(p_t=0.3, sigma_t=0.8),          # area
    "area-keep": lambda: AreaKeep(keep=0.5, by="score"),   # area
    "spread": lambda: Spread(keep=0.5),                     # keypoint (over-detects by 2)
    "auto": lambda: None,                                   # the default (keypoint level)
}


def _fixed_f(shape, p_t, sigma_t):
    """F of Fixed on the ramp, from the test double's own float32 ramps."""
    h, w = shape
    P = np.linspace(0, 1, w, dtype=np.float32)[None].repeat(h, 0)
    U = np.linspace(0, 1, h, dtype=np.float32)[:, None].repeat(w, 1)
    return (P >= p_t) & (U <= sigma_t)


@pytest.mark.parametrize("mode", ["filter", "mask"])
@pytest.mark.parametrize("with_mask", [False, True], ids=["no-mask", "partial-mask"])
@pytest.mark.parametrize("policy_name", list(POLICIES))
@pytest.mark.parametrize("det_name", list(DETECTORS))
def test_no_keypoint_escapes(det_name, policy_name, with_mask, mode, image, ramp_pixer):
    shape = image.shape[:2]
    user = _user_mask(shape) if with_mask else None
    inner = DETECTORS[det_name](shape)
    policy = POLICIES[policy_name]()
    det = pixer_cv.wrap(inner, model=ramp_pixer, policy=policy, mode=mode)
    kps = det.detect(image, user)
    assert len(kps) > 0
    rows, cols = _pixels(kps, shape)
    if user is not None:
        assert (user[rows, cols] > 0).all()
    if policy_name == "fixed":
        assert _fixed_f(shape, 0.3, 0.8)[rows, cols].all()
    elif policy_name == "area-keep":
        F = det.last_featureness.mask
        assert 0.4 < (F > 0).mean() < 0.6          # a real half-area F, not all-keep
        assert (F[rows, cols] > 0).all()
    else:  # keypoint level: the count is the policy's target of the bare count
        n_cand, n_bare = det.last_counts
        target = det.policy.target(n_bare)
        if det_name == "ignores-mask":
            # no lever: the candidates are its whole grid (n_bare = all of them); only those
            # inside the user mask may be chosen
            assert n_bare == n_cand == len(inner.points)
            inside = len(inner.points) if user is None else int(
                (user[_pixels(inner._kps(), shape)] > 0).sum())
            assert len(kps) == min(target, inside)
        else:
            # the bare count is what the bare detector returns with the user's mask; the
            # candidates are what the detector returns with its lever moved by the pool (2) —
            # ORB's cap 500 → ⌈2·500⌉ = 1000, FAST's threshold 30 → ⌊30/2⌋ = 15 — cut to the
            # ⌈2 · bare⌉ strongest
            assert n_bare == len(DETECTORS[det_name](shape).detect(image, user))
            at_lever = LEVER_MOVED[det_name]().detect(image, user)
            assert n_cand == min(math.ceil(det.policy.pool * n_bare), len(at_lever))
            assert len(kps) == target
    if det_name == "ignores-mask" and user is not None:  # the test can fail: keypoints outside
        assert (user[_pixels(inner._kps(), shape)] == 0).sum() > 50


@pytest.mark.parametrize("mode", ["filter", "mask"])
@pytest.mark.parametrize("policy_name", ["fixed", "spread"])
def test_mask_ignoring_detector_descriptors_stay_aligned(policy_name, mode, image, ramp_pixer):
    """detectAndCompute: the kept rows are the kept keypoints' own (row k holds k)."""
    shape = image.shape[:2]
    user = _user_mask(shape)
    inner = MaskIgnoringDetector(shape)
    det = pixer_cv.wrap(inner, model=ramp_pixer, policy=POLICIES[policy_name](), mode=mode)
    kps, des = det.detectAndCompute(image, user)
    assert len(kps) > 0 and len(des) == len(kps)
    assert [k.class_id for k in kps] == (des[:, 0].astype(int) + 256 * des[:, 1].astype(int)).tolist()
    rows, cols = _pixels(kps, shape)
    assert (user[rows, cols] > 0).all()
    if policy_name == "fixed":
        assert _fixed_f(shape, 0.3, 0.8)[rows, cols].all()


@pytest.mark.parametrize("det_name", ["ORB", "ignores-mask"])
def test_filter_mode_area_policy_keeps_exactly_the_bare_keypoints_inside(det_name, image, ramp_pixer):
    """Filter mode, Fixed: the result is exactly the bare detector's keypoints (run with the
    user mask) whose pixel is in F ∧ user mask, in the detector's order."""
    shape = image.shape[:2]
    user = _user_mask(shape)
    F = _fixed_f(shape, 0.3, 0.8)
    bare = DETECTORS[det_name](shape).detect(image, user)
    rows, cols = _pixels(bare, shape)
    expect = [(k.pt, k.octave, k.response) for k, r, c in zip(bare, rows, cols) if F[r, c] and user[r, c]]
    det = pixer_cv.wrap(DETECTORS[det_name](shape), model=ramp_pixer, policy=Fixed(0.3, 0.8))
    got = [(k.pt, k.octave, k.response) for k in det.detect(image, user)]
    assert len(expect) > 20 and got == expect
