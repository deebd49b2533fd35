"""The ratio-test matcher: Lowe's rule and the correspondence orders, on real descriptors."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.eval.matching import ratio_test_match


@pytest.fixture(scope="module")
def described(kitti_frame):
    orb = cv2.ORB_create(800)
    k0, d0 = orb.detectAndCompute(kitti_frame, None)
    shifted = np.roll(kitti_frame, 3, axis=1)
    k1, d1 = orb.detectAndCompute(shifted, None)
    return d1, d0


def test_ratio_rule_and_orders(described):
    d1, d0 = described
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    qi, ti = ratio_test_match(matcher, d1, d0, 0.8)
    pairs = matcher.knnMatch(d1, d0, k=2)
    expect = [p[0].queryIdx for p in pairs if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    assert qi.tolist() == expect and len(qi) > 100
    strict, _ = ratio_test_match(matcher, d1, d0, 0.5)
    assert set(strict.tolist()) < set(qi.tolist())
    # distance order: the ratio best-first
    qd, td = ratio_test_match(matcher, d1, d0, 0.8, "distance")
    ratios = [pairs[q][0].distance / pairs[q][1].distance for q in qd]
    assert ratios == sorted(ratios) and sorted(qd.tolist()) == sorted(qi.tolist())
    # featureness order: min(score_cur, score_ref) best-first
    rng = np.random.default_rng(0)
    sc, sr = rng.random(len(d1)), rng.random(len(d0))
    qf, tf = ratio_test_match(matcher, d1, d0, 0.8, "featureness", sc, sr)
    s = np.minimum(sc[qf], sr[tf])
    assert (np.diff(s) <= 0).all() and sorted(qf.tolist()) == sorted(qi.tolist())


def test_degenerate_inputs(described):
    d1, d0 = described
    m = cv2.BFMatcher(cv2.NORM_HAMMING)
    for a, b in ((None, d0), (d1, None), (d1, d0[:1])):
        qi, ti = ratio_test_match(m, a, b)
        assert qi.dtype == np.int64 and len(qi) == len(ti) == 0
    with pytest.raises(ValueError, match="order"):
        ratio_test_match(m, d1, d0, order="best")
    with pytest.raises(ValueError, match="score"):
        ratio_test_match(m, d1, d0, order="featureness")
