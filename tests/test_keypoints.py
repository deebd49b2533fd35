"""pixer_cv.keypoints: keypoint tuples as arrays (exact values)."""
from __future__ import annotations

import cv2
import numpy as np

from pixer_cv.keypoints import pick, responses, xy


def test_responses_and_pick_exact():
    kps = tuple(cv2.KeyPoint(float(i), 0.0, 1.0, -1, r) for i, r in enumerate([0.5, 2.25, 1.0]))
    assert responses(kps).tolist() == [0.5, 2.25, 1.0] and responses(kps).dtype == np.float64
    assert responses(()).shape == (0,)
    assert [kp.pt[0] for kp in pick(kps, np.array([2, 0]))] == [2.0, 0.0]  # in the given order
    one = pick(kps, np.array([1]))
    assert isinstance(one, tuple) and len(one) == 1 and one[0].response == 2.25
    assert pick(kps, np.array([], np.int64)) == ()


def test_xy_exact():
    kps = (cv2.KeyPoint(1.5, 2.25, 1.0), cv2.KeyPoint(0.0, 7.0, 1.0))
    assert xy(kps).tolist() == [[1.5, 2.25], [0.0, 7.0]] and xy(kps).dtype == np.float64
    assert xy(()).shape == (0, 2)
