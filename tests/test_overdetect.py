"""Over-detection (pixer_cv.overdetect): the bare count is recovered exactly, levers restored."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv import features
from pixer_cv.overdetect import Knob, OverDetector, find_knob


def _positions(kps):
    return {(round(k.pt[0], 3), round(k.pt[1], 3)) for k in kps}


@pytest.mark.parametrize("name", ["ORB", "SIFT", "GFTT_RAW", "FAST_RAW", "FAST25", "BRISK", "GFTT", "FAST"])
def test_bare_count_is_exact_and_levers_are_restored(kitti_frame, name):
    if name == "BRISK" and not hasattr(cv2, "BRISK_create"):
        pytest.skip("no BRISK in this OpenCV")
    det = features.create(name)
    method = "detectAndCompute" if hasattr(det, "compute") and name not in ("GFTT_RAW", "FAST_RAW", "FAST25") else "detect"
    bare = getattr(det, method)(kitti_frame, None)
    bare_kps = bare[0] if method == "detectAndCompute" else bare
    target, knob = find_knob(det)
    before = knob.value(target)
    cands = OverDetector(det, 2.0).candidates(method, kitti_frame, None)
    assert knob.value(target) == before  # restored
    assert cands.n_bare == len(bare_kps)
    assert len(cands.keypoints) > 1.3 * len(bare_kps)  # really more candidates
    assert len(cands.keypoints) <= int(np.ceil(2.0 * len(bare_kps))) + (len(bare_kps) if knob.kind == "cap" else 0)
    if method == "detectAndCompute":
        assert cands.descriptors.shape[0] == len(cands.keypoints)
    if name in ("FAST_RAW", "FAST25", "GFTT_RAW", "GFTT", "FAST"):  # bare keypoints ⊂ candidates
        assert _positions(bare_kps) <= _positions(cands.keypoints)


def test_factor_one_is_the_bare_detector(kitti_frame):
    orb = cv2.ORB_create(500)
    cands = OverDetector(orb, 1.0).candidates("detect", kitti_frame, None)
    assert cands.factor == 1.0 and cands.n_bare == len(cands.keypoints) == 500


def test_lever_is_restored_when_the_detector_raises():
    orb = cv2.ORB_create(700)
    with pytest.raises(cv2.error):
        OverDetector(orb, 2.0).candidates("detect", np.zeros((64, 64), np.float64), None)
    assert orb.getMaxFeatures() == 700


def test_unknown_detector_is_not_over_detected(kitti_frame):
    class Custom:
        def detect(self, image, mask=None):
            return cv2.FastFeatureDetector_create(40).detect(image, mask)

    cands = OverDetector(Custom(), 2.0).candidates("detect", kitti_frame, None)
    assert cands.factor == 1.0 and cands.n_bare == len(cands.keypoints)


def test_unlimited_cap_falls_back_to_the_threshold_knob():
    sift = cv2.SIFT_create(0)  # nfeatures = 0: unlimited → contrast threshold lever
    target, knob = find_knob(sift)
    assert knob.kind == "threshold" and knob.getter == "getContrastThreshold"
    assert find_knob(cv2.ORB_create(0)) is None  # ORB with 0 features has no lever


def test_knob_values_closed_form():
    cap = Knob("getMaxFeatures", "setMaxFeatures", "cap")
    thr = Knob("getThreshold", "setThreshold", "threshold")
    flt = Knob("getContrastThreshold", "setContrastThreshold", "threshold", integer=False)
    assert cap.over_value(1000, 1.5) == 1500 and cap.over_value(7, 1.5) == 11  # ceil
    assert thr.over_value(25, 2.0) == 12 and thr.over_value(1, 2.0) == 1  # floor, never < 1
    assert flt.over_value(0.04, 2.0) == pytest.approx(0.02)
    with pytest.raises(ValueError):
        Knob("a", "b", "speed")


def test_bad_factor_raises(kitti_frame):
    with pytest.raises(ValueError, match="factor"):
        OverDetector(cv2.ORB_create(), 0.5).candidates("detect", kitti_frame, None)
    with pytest.raises(ValueError, match="factor"):
        OverDetector(cv2.ORB_create(), float("nan"))


def test_candidate_detector_reports_the_bare_count(kitti_frame):
    cd = OverDetector(cv2.ORB_create(800), 2.0)
    kps, des = cd.detectAndCompute(kitti_frame, None)
    assert cd.last_n_bare == 800 and len(kps) == len(des) > 1200
    assert cd.detector.getMaxFeatures() == 800


def test_orb_level_quotas_closed_form():
    from pixer_cv.overdetect import orb_level_quotas

    # 2000·(1−1/1.2)/(1−1.2^−8) = 434.35 → 434; ×(1/1.2) each level: 361.96, 301.63, 251.36,
    # 209.47, 174.55, 145.46 → 362, 302, 251, 209, 175, 145; the last level the remainder
    # 2000 − 1878 = 122
    assert orb_level_quotas(2000, 1.2, 8) == [434, 362, 302, 251, 209, 175, 145, 122]
    assert sum(orb_level_quotas(1000, 1.5, 5)) == 1000


def test_orb_bare_count_when_levels_run_short(kitti_frame):
    """A small, low-texture crop: ORB's coarse levels fill less than their quota, so the bare
    count is below min(cap, candidates); the per-level rule recovers it exactly."""
    img = np.ascontiguousarray(kitti_frame[100:300, 300:700])
    orb = cv2.ORB_create(2000)
    bare = len(orb.detect(img, None))
    cands = OverDetector(orb, 1.5).candidates("detect", img, None)
    assert bare < 2000 and cands.n_bare == bare
    assert min(2000, len(cands.keypoints)) > bare  # the naive count would overshoot


@pytest.mark.parametrize("name,method", [("SIFT", "detectAndCompute"), ("SIFT", "detect"),
                                         ("GFTT", "detectAndCompute"), ("GFTT", "detect"),
                                         ("GFTT_RAW", "detect")])
def test_a_cap_not_reached_lowers_the_threshold_on_a_second_twin(kitti_frame, name, method):
    """A cap of 5000 on a KITTI frame is never reached (fewer keypoints pass the threshold):
    the cap alone adds no candidate (what the default does); widened (the utility veto's
    pool), the second twin's lowered threshold does. The bare count stays exact, every bare
    keypoint is a candidate, the caller's detector unchanged."""
    det = features.create(name, nfeatures=5000)
    target, knob = find_knob(det)
    assert knob.kind == "cap" and knob.widen is not None
    low = knob.widen.value(target)
    bare = getattr(det, method)(kitti_frame, None)
    bare_kps = bare[0] if method == "detectAndCompute" else bare
    assert len(bare_kps) < 5000
    plain = OverDetector(det, 1.5).candidates(method, kitti_frame, None)  # the default keeps its pool
    assert len(plain.keypoints) == len(bare_kps) == plain.n_bare
    cands = OverDetector(det, 1.5, widen=True).candidates(method, kitti_frame, None)
    assert cands.n_bare == len(bare_kps)
    assert len(bare_kps) < len(cands.keypoints) <= int(np.ceil(1.5 * len(bare_kps)))
    assert _positions(bare_kps) <= _positions(cands.keypoints)
    assert knob.widen.value(target) == low and knob.value(target) == 5000
    if method == "detectAndCompute":
        assert cands.descriptors.shape[0] == len(cands.keypoints)


def test_the_documented_path_of_one_detect_and_compute(kitti_frame):
    """The module docstring's table: which object each call goes to, and how many calls."""
    from pixer_cv import features

    def calls_of(det, factor=1.5, widen=False):
        over = OverDetector(det, factor, widen)
        lever = over.lever()
        seen = []

        def invoke(obj, method, *a, **k):
            who = "twin" if lever is not None and obj is lever.twin else (
                "widened" if lever is not None and obj is lever.widened else "caller")
            seen.append((who, method))
            return getattr(obj, method)(*a, **k)

        over.candidates("detectAndCompute", kitti_frame, None, call=invoke)
        return seen

    assert calls_of(cv2.ORB_create(2000)) == [("twin", "detectAndCompute")]
    assert calls_of(features.create("FAST")) == [("twin", "detect"), ("caller", "compute")]
    if hasattr(cv2, "BRISK_create"):
        assert calls_of(cv2.BRISK_create()) == [("twin", "detectAndCompute"), ("caller", "detect")]
    assert calls_of(cv2.ORB_create(2000), factor=1.0) == [("caller", "detectAndCompute")]
    small = cv2.resize(kitti_frame, (320, 96))
    sift = cv2.SIFT_create(5000)  # a cap this frame never reaches

    def widened_calls():
        over = OverDetector(sift, 1.5, widen=True)
        lever = over.lever()
        seen = []
        over.candidates("detectAndCompute", small, None,
                        call=lambda o, m, *a, **k: seen.append("widened" if o is lever.widened else "twin")
                        or getattr(o, m)(*a, **k))
        return seen

    assert widened_calls() == ["twin", "widened"]
