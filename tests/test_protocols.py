"""The named detector protocols and probes (issue #29): each probe is answered by pixer_cv's
own objects only — a wrapper never forwards a probe name to the user's detector."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.overdetect import OverDetector
from pixer_cv.protocols import (PROBES, Describer, Feature2DLike, bare_count, recorded_area,
                                reported_cost)


class UsersDetector:
    """A user's detector that happens to use pixer_cv's probe names for its own things."""

    last_n_bare = 7
    mask_area_pct = 12.5
    colour = "red"

    def __init__(self):
        self.orb = cv2.ORB_create(300)

    def detect(self, image, mask=None):
        return self.orb.detect(image, mask)

    def detectAndCompute(self, image, mask=None):
        return self.orb.detectAndCompute(image, mask)

    def compute(self, image, kps, des=None):
        return self.orb.compute(image, kps, des)

    def defaultNorm(self):
        return cv2.NORM_HAMMING

    def reported_cost_ms(self):
        return 99.0


def test_probes_read_pixer_cvs_own_objects_only(kitti_frame, random_pixer):
    user = UsersDetector()
    with pytest.warns(UserWarning, match="no over-detection lever"):
        w = pixer_cv.wrap(user, model=random_pixer)
    for name in PROBES - {"last_featureness", "keypoint_featureness"}:  # the wrapper's own two
        assert not hasattr(w, name), name
    assert bare_count(w) is None and reported_cost(w) is None and recorded_area(w) is None
    assert w.colour == "red"  # other attributes are still forwarded
    cands = OverDetector(cv2.ORB_create(500), 1.5)
    cands.detect(kitti_frame)
    assert bare_count(cands) == 500 and reported_cost(cands) is None


def test_feature2d_like_covers_cv2_adapters_and_the_wrapper(random_pixer):
    orb = cv2.ORB_create()
    w = pixer_cv.wrap(orb, model=random_pixer)
    for det in (orb, w, pixer_cv.create("GFTT"), UsersDetector()):
        assert isinstance(det, Feature2DLike) and isinstance(det, Describer)
    assert isinstance(cv2.FastFeatureDetector_create(), Feature2DLike)
    assert not isinstance(np.zeros(3), Feature2DLike)
