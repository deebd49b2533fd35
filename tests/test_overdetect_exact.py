"""Exact over-detection counts with detectors whose output is known (issue #23): the lever
values, the bare count and the cut to ⌈factor · bare⌉ candidates."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.overdetect import Knob, OverDetector

IMG = np.zeros((32, 32), np.uint8)
RESPONSES = [15.0, 30.0, 16.0, 20.0, 17.0, 25.0, 18.0]  # detector order


class FastFeatureDetector:
    """Looks like cv2's FAST to the knob registry (by type name): returns the keypoints of
    :data:`RESPONSES` whose response is ≥ its threshold, in that order."""

    def __init__(self, threshold):
        self.threshold = threshold
        self.set_calls = []

    def getThreshold(self):
        return self.threshold

    def setThreshold(self, value):
        self.set_calls = self.set_calls + [value]  # per object: a twin records its own
        self.threshold = value

    def detect(self, image, mask=None):
        return tuple(cv2.KeyPoint(2.0 + 4 * i, 3.0, 7.0, -1, r)
                     for i, r in enumerate(RESPONSES) if r >= self.threshold)


class CappedDetector:
    """A duck-typed capped detector (getMaxFeatures/setMaxFeatures): the first ``cap`` of its
    ``available`` keypoints, strongest first."""

    def __init__(self, cap, available):
        self.cap, self.available = cap, available

    def getMaxFeatures(self):
        return self.cap

    def setMaxFeatures(self, value):
        self.cap = value

    def detect(self, image, mask=None):
        return tuple(cv2.KeyPoint(1.0 + i, 1.0, 7.0, -1, 100.0 - i)
                     for i in range(min(self.cap, self.available)))


def test_knob_over_values_at_the_boundaries():
    cap = Knob("getMaxFeatures", "setMaxFeatures", "cap")
    thr = Knob("getThreshold", "setThreshold", "threshold")
    flt = Knob("getThreshold", "setThreshold", "threshold", integer=False)
    # caps: ⌈c·f⌉: 333·1.5 = 499.5 → 500; 1000·2 = 2000 exactly; 1·1.01 → 2
    assert [cap.over_value(c, f) for c, f in ((333, 1.5), (1000, 2.0), (1, 1.01))] == [500, 2000, 2]
    # integer thresholds: ⌊t/f⌋, at least 1: 20/1.5 = 13.3 → 13; 20/2 = 10; 3/4 → 1
    assert [thr.over_value(t, f) for t, f in ((20, 1.5), (20, 2.0), (3, 4.0))] == [13, 10, 1]
    # float thresholds: t/f exactly, may go below 1
    assert flt.over_value(0.5, 4.0) == 0.125
    assert cap.over_value(7, 1.0) == 7 and thr.over_value(7, 1.0) == 7


def test_threshold_knob_counts_the_bare_keypoints_by_response():
    """Threshold 20, factor 1.5: a private twin's lever goes to ⌊20/1.5⌋ = 13 (all 7 keypoints
    pass 13); the caller's detector is never set. Bare count = responses ≥ 20 (20 itself included): 30, 20, 25 →
    3. Candidates ⌈1.5·3⌉ = 5: the 5 strongest (drop 15 and 16, indices 0 and 2), in the
    detector's order: responses 30, 20, 17, 25, 18."""
    det = FastFeatureDetector(20)
    c = OverDetector(det, 1.5).candidates("detect", IMG, None)
    assert det.set_calls == [] and det.getThreshold() == 20
    assert c.n_bare == 3 and c.factor == 1.5
    assert [kp.response for kp in c.keypoints] == [30.0, 20.0, 17.0, 25.0, 18.0]


def test_threshold_knob_factor_two_and_no_cut():
    """Factor 2: lever 10 (all 7), bare 3, limit ⌈2·3⌉ = 6 → drop only the weakest (15)."""
    det = FastFeatureDetector(20)
    c = OverDetector(det, 2.0).candidates("detect", IMG, None)
    assert c.n_bare == 3 and [kp.response for kp in c.keypoints] == [30.0, 16.0, 20.0, 17.0, 25.0, 18.0]
    # factor 3: limit 9 ≥ 7 → every candidate, in order
    c = OverDetector(FastFeatureDetector(20), 3.0).candidates("detect", IMG, None)
    assert c.n_bare == 3 and [kp.response for kp in c.keypoints] == RESPONSES
    # factor 1: the bare detector, its own count, the lever untouched
    det = FastFeatureDetector(20)
    c = OverDetector(det, 1.0).candidates("detect", IMG, None)
    assert det.set_calls == [] and c.n_bare == 3 and c.factor == 1.0
    assert [kp.response for kp in c.keypoints] == [30.0, 20.0, 25.0]


def test_cap_knob_bare_count_is_the_cap_or_what_the_image_has():
    """Cap 3, factor 1.5 → cap ⌈4.5⌉ = 5 for the call. With 10 available: 5 candidates, bare
    count min(3, 5) = 3. With only 2 available: 2 candidates, bare count min(3, 2) = 2."""
    det = CappedDetector(3, 10)
    c = OverDetector(det, 1.5).candidates("detect", IMG, None)
    assert len(c.keypoints) == 5 and c.n_bare == 3 and det.getMaxFeatures() == 3
    c = OverDetector(CappedDetector(3, 2), 1.5).candidates("detect", IMG, None)
    assert len(c.keypoints) == 2 and c.n_bare == 2


def test_the_callers_lever_is_untouched_by_a_failing_call():
    class Boom(FastFeatureDetector):
        def detect(self, image, mask=None):
            raise RuntimeError("boom")

    Boom.__name__ = "FastFeatureDetector"  # the knob registry looks types up by name
    det = Boom(20)
    with pytest.raises(RuntimeError):
        OverDetector(det, 2.0).candidates("detect", IMG, None)
    assert det.set_calls == [] and det.getThreshold() == 20


SIFT_RESP = [0.09, 0.05, 0.03, 0.07, 0.02, 0.045, 0.035, 0.06, 0.01]


class SIFT:
    """Looks like cv2's SIFT to the knob registry: the keypoints of ``responses`` at or above
    the contrast threshold, the ``nfeatures`` strongest, in list order."""

    def __init__(self, nfeatures, contrast, responses=SIFT_RESP):
        self.nfeatures, self.contrast, self.responses = nfeatures, contrast, list(responses)

    def getNFeatures(self):
        return self.nfeatures

    def setNFeatures(self, n):
        self.nfeatures = n

    def getContrastThreshold(self):
        return self.contrast

    def setContrastThreshold(self, c):
        self.contrast = c

    def detect(self, image, mask=None):
        ok = [i for i, r in enumerate(self.responses) if r >= self.contrast]
        ok = sorted(sorted(ok, key=lambda i: -self.responses[i])[: self.nfeatures])
        return tuple(cv2.KeyPoint(2.0 + 4 * i, 3.0, 7.0, -1, self.responses[i]) for i in ok)


@pytest.mark.parametrize("extra", [[], [0.041, 0.042]])
def test_the_widened_twin_is_cut_to_ceil_factor_times_the_bare_count(extra):
    """nfeatures 5, contrast 0.06, factor 1.5. The twin (cap 8) finds only 0.09, 0.07, 0.06:
    bare count min(5, 3) = 3, the cap not reached; the widened twin (cap 8, contrast 0.04)
    finds 0.09, 0.05, 0.07, 0.045, 0.06 (and 0.041, 0.042 when present) and is cut to
    ⌈1.5 · 3⌉ = 5 (not ⌊4.5⌋ = 4, not from its own count) strongest, in the detector's order."""
    det = SIFT(5, 0.06, SIFT_RESP + extra)
    c = OverDetector(det, 1.5, widen=True).candidates("detect", IMG, None)
    assert c.n_bare == 3 and det.getContrastThreshold() == 0.06 and det.getNFeatures() == 5
    assert [round(kp.response, 6) for kp in c.keypoints] == [0.09, 0.05, 0.07, 0.045, 0.06]
    # without widening: the twin's 3 candidates only
    c = OverDetector(SIFT(5, 0.06, SIFT_RESP + extra), 1.5).candidates("detect", IMG, None)
    assert [round(kp.response, 6) for kp in c.keypoints] == [0.09, 0.07, 0.06]


class GFTTDetector:
    """Looks like cv2's GFTT: corners of quality ≥ ``quality`` strongest first, at most
    ``cap``; corner i at x = 2 + 4i."""

    RESP = [0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2]

    def __init__(self, cap, quality):
        self.cap, self.quality = cap, quality

    def getMaxFeatures(self):
        return self.cap

    def setMaxFeatures(self, n):
        self.cap = n

    def getQualityLevel(self):
        return self.quality

    def setQualityLevel(self, q):
        self.quality = q

    def detect(self, image, mask=None):
        return tuple(cv2.KeyPoint(2.0 + 4 * i, 3.0, 7.0, -1, r)
                     for i, r in enumerate(self.RESP) if r >= self.quality)[: self.cap]


class BorderExtractor:
    """Drops keypoints with x < 5 (as cv2 extractors drop border keypoints); one byte each."""

    def compute(self, image, keypoints, descriptors=None):
        kept = [kp for kp in keypoints if kp.pt[0] >= 5]
        return tuple(kept), np.array([[int(kp.pt[0])] for kp in kept], np.uint8).reshape(-1, 1)


@pytest.mark.parametrize("cap,quality,widen,want", [
    (3, 0.25, False, [0.8, 0.7, 0.6, 0.5]),  # twin cap 5: corners 0-4, compute drops 0
    (5, 0.65, True, [0.8, 0.7, 0.6, 0.5]),   # twin finds 0-2 < ⌈1.5·3⌉ = 5: widened (q 0.433): 0-4
    (5, 0.65, False, [0.8, 0.7]),
])
def test_a_detector_extractor_pair_is_cut_before_describing(cap, quality, widen, want):
    """The pair's candidates are the twin's corners cut to ⌈1.5 · bare⌉, then described; the
    bare count is the bare pair's detectAndCompute count (bare corners surviving compute)."""
    from pixer_cv.features import DetectWithDescribe

    pair = DetectWithDescribe(GFTTDetector(cap, quality), BorderExtractor(), "GFTT")
    bare_kps, _ = pair.detectAndCompute(IMG, None)
    c = OverDetector(pair, 1.5, widen=widen).candidates("detectAndCompute", IMG, None)
    assert [round(kp.response, 6) for kp in c.keypoints] == want
    assert c.n_bare == len(bare_kps) == 2
    assert c.descriptors.ravel().tolist() == [int(kp.pt[0]) for kp in c.keypoints]
    assert pair.detector.getMaxFeatures() == cap and pair.detector.getQualityLevel() == quality


# ---------------------------------------------------------------- vectorised helpers (issue #42)
def test_positions_round_like_python():
    """Half-way ties (0.0625 → 0.062, 0.1875 → 0.188: half to even), a float32 value with a long
    binary tail, an integer, and a negative coordinate: the same values as ``round(v, 3)``."""
    from pixer_cv.overdetect import _positions

    xs = [0.0625, 0.1875, 10.123456789, 7.0, -0.0004]
    ys = [3.0005, 1.0, 2.5, 0.0, 4.4445]
    kps = [cv2.KeyPoint(x, y, 1.0) for x, y in zip(xs, ys)]
    got = _positions(kps)
    want = [complex(round(k.pt[0], 3), round(k.pt[1], 3)) for k in kps]
    assert got.tolist() == want
    assert got[0] == complex(0.062, round(np.float32(3.0005).item(), 3))
    assert got[1].real == 0.188 and got[3] == complex(7.0, 0.0)
    assert _positions(()).shape == (0,)


def test_positions_match_python_round_on_many_float32_values():
    from pixer_cv.overdetect import _positions

    rng = np.random.default_rng(0)
    vals = np.concatenate([rng.uniform(0, 1300, 4000), np.arange(0, 4, 1 / 2048)]).astype(np.float32)
    kps = [cv2.KeyPoint(float(v), float(v), 1.0) for v in vals]
    assert _positions(kps).real.tolist() == [round(k.pt[0], 3) for k in kps]
