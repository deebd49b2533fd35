"""Private twins (pixer_cv.twin) and the caller's detector never changing (issue #26)."""
from __future__ import annotations

import copy
import pickle
import threading
import warnings

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv import features
from pixer_cv.overdetect import OverDetector, find_knob
from pixer_cv.twin import clone, state_key
from pixer_cv.wrapper import source_cap


def _opencv_detectors():
    dets = [cv2.ORB_create(777, 1.3, 6, fastThreshold=7), cv2.SIFT_create(500, contrastThreshold=0.03),
            cv2.SIFT_create(300, enable_precise_upscale=True), cv2.FastFeatureDetector_create(30, False),
            cv2.AgastFeatureDetector_create(15), cv2.GFTTDetector_create(300, 0.02, 4, 5)]
    if hasattr(cv2, "BRISK_create"):
        dets += [cv2.BRISK_create(40, 2), cv2.AKAZE_create(threshold=0.002)]
    return dets


@pytest.mark.parametrize("det", _opencv_detectors(), ids=lambda d: type(d).__name__)
def test_twin_reproduces_the_original_exactly(det, kitti_frame):
    twin = clone(det)
    assert twin is not None and twin is not det and state_key(twin) == state_key(det)
    a, b = det.detect(kitti_frame, None), twin.detect(kitti_frame, None)
    assert sorted((k.pt, k.size, k.octave) for k in a) == sorted((k.pt, k.size, k.octave) for k in b)


def test_no_twin_where_a_parameter_has_no_getter():
    if not hasattr(cv2, "BRISK_create"):
        pytest.skip("no BRISK in this OpenCV")
    custom = cv2.BRISK_create([1.0, 3.0, 5.0], [6, 10, 14])  # a custom pattern: no getter
    assert clone(custom) is None and OverDetector(custom, 2.0).lever() is None
    assert clone(cv2.MSER_create()) is None


def test_shared_orb_two_wrappers_two_threads_and_bare_calls(kitti_frame):
    """Acceptance: one ORB(2000) shared by two wrappers (≥ 40 calls each, two threads) while a
    third thread calls it bare: its cap is 2000 at the end, every bare call returns the bare
    count, every wrapped call the configured count."""
    orb = cv2.ORB_create(2000)
    n_bare = len(orb.detect(kitti_frame, None))
    model = pixer_cv.Pixer.from_pretrained()
    wrappers = [pixer_cv.wrap(orb, model=model), pixer_cv.wrap(orb, model=model)]
    counts = {"w0": [], "w1": [], "bare": []}
    errors = []

    def run(key, fn, n):
        try:
            for _ in range(n):
                counts[key].append(len(fn(kitti_frame, None)))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=("w0", wrappers[0].detect, 40)),
               threading.Thread(target=run, args=("w1", wrappers[1].detect, 40)),
               threading.Thread(target=run, args=("bare", orb.detect, 60))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert orb.getMaxFeatures() == 2000
    assert counts["bare"] == [n_bare] * 60
    assert counts["w0"] == [n_bare] * 40 and counts["w1"] == [n_bare] * 40


def test_the_callers_setter_is_seen_and_never_overwritten(kitti_frame):
    orb = cv2.ORB_create(500)
    w = pixer_cv.wrap(orb)
    assert len(w.detect(kitti_frame)) == 500 and orb.getMaxFeatures() == 500
    orb.setMaxFeatures(300)  # directly on the original: the next call builds a new twin
    assert len(w.detect(kitti_frame)) == 300 and orb.getMaxFeatures() == 300
    w.setMaxFeatures(400)  # forwarded
    assert orb.getMaxFeatures() == 400 and len(w.detect(kitti_frame)) == 400


def test_only_pixer_cvs_own_pair_is_descended_into(kitti_frame):
    class LeftHalf:
        """A user's detector with a ``.detector`` attribute: its own detect must be used."""

        def __init__(self):
            self.detector = cv2.ORB_create(500)

        def detect(self, image, mask=None):
            return tuple(k for k in self.detector.detect(image, mask) if k.pt[0] < image.shape[1] / 2)

        def compute(self, image, kps, des=None):
            return self.detector.compute(image, kps, des)

        def detectAndCompute(self, image, mask, des=None, use=False):
            return self.compute(image, self.detect(image, mask))

    user = LeftHalf()
    assert find_knob(user) is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kps, _ = pixer_cv.wrap(user).detectAndCompute(kitti_frame, None)
    assert kps and all(k.pt[0] < kitti_frame.shape[1] / 2 for k in kps)
    assert find_knob(features.create("GFTT"))[0].__class__.__name__ == "GFTTDetector"


def test_wrap_of_a_wrap_keeps_the_cap(kitti_frame):
    orb = cv2.ORB_create(500)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ww = pixer_cv.wrap(pixer_cv.wrap(orb))
    assert len(ww.detect(kitti_frame)) == 500 and orb.getMaxFeatures() == 500


@pytest.mark.parametrize("name", ["SILK", "XFEAT"])
def test_learned_detectors_have_a_lever(name, kitti_frame):
    """Acceptance: the bare count ± 5 %, ≥ 10 % of keypoints not among the bare ones,
    descriptors aligned (each row is the detector's own descriptor of that keypoint)."""
    try:
        det = features.create(name)
    except ImportError as exc:
        pytest.skip(f"{name} not installed: {exc}")
    assert det.getMaxFeatures() == 2000
    bare_kps, _ = det.detectAndCompute(kitti_frame, None)
    w = pixer_cv.wrap(det)
    kps, des = w.detectAndCompute(kitti_frame, None)
    assert det.getMaxFeatures() == 2000
    assert abs(len(kps) - len(bare_kps)) <= 0.05 * len(bare_kps)
    bare = {k.pt for k in bare_kps}
    assert sum(k.pt not in bare for k in kps) >= 0.10 * len(kps)
    _, ref = det.compute(kitti_frame, kps)
    assert des.shape == ref.shape and np.allclose(des, ref, atol=1e-5)


def test_learned_setter_refuses_non_counts():
    det = features.create("SILK")
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError):
            det.setMaxFeatures(bad)
    det.setMaxFeatures(7)
    assert det.getMaxFeatures() == 7 == det.max_keypoints


class _CountingPixer(pixer_cv.Pixer):
    calls = 0

    def coarse_maps_batch(self, images):
        type(self).calls += 1
        return super().coarse_maps_batch(images)


def test_no_lever_and_keep_all_does_not_run_the_network(kitti_frame):
    import pixer_cv.wrapper as wrapper_mod

    class Plain:
        def detect(self, image, mask=None):
            return tuple(cv2.ORB_create(300).detect(image, mask))

    model = _CountingPixer(preset="lite", backend="torch")
    wrapper_mod._WARNED.discard("Plain")
    with pytest.warns(UserWarning, match="no over-detection lever") as record:
        w = pixer_cv.wrap(Plain(), model=model)
        pixer_cv.wrap(Plain(), model=model)  # the same type: no second warning
    assert len(record) == 1
    assert len(w.detect(kitti_frame)) == 300 and _CountingPixer.calls == 0
    with pytest.raises(ValueError, match="computed no featureness"):
        w.keypoint_featureness(w.detect(kitti_frame))


def test_calls_that_move_no_lever_run_concurrently(camera):
    """Two calls of one wrapper (an area policy) overlap: each waits inside the detector for
    the other (a barrier that would time out if the wrapper serialised its calls)."""
    barrier = threading.Barrier(2, timeout=20)

    class Meeting:
        def detect(self, image, mask=None):
            barrier.wait()
            return tuple(cv2.ORB_create(100).detect(image, mask))

    w = pixer_cv.wrap(Meeting(), policy="area-keep:0.5,score")
    out, errors = [], []

    def run():
        try:
            out.append(len(w.detect(camera)))
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=run) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(out) == 2


def test_copies_are_independent_and_pickle_says_why(kitti_frame):
    orb = cv2.ORB_create(400)
    w = pixer_cv.wrap(orb)
    w.detect(kitti_frame)
    c, d = copy.copy(w), copy.deepcopy(w)
    assert c.detector is orb and d.detector is not orb
    assert c._over is not w._over and c._local is not w._local and d._over is not w._over
    assert c.last_counts is None and d.detector.getMaxFeatures() == 400
    assert len(c.detect(kitti_frame)) == len(d.detect(kitti_frame)) == 400
    with pytest.raises(TypeError, match="cannot be pickled"):
        pickle.dumps(w)


def test_count_setter_round_trip_is_stable():
    """spread:0.5 on ORB(500): the wrapper reports 250; setting 250 back changes nothing, three
    times; setting 100 gives the detector the smallest cap whose half is 100 (⌊c/2 + ½⌋ = 100 →
    c = 199)."""
    orb = cv2.ORB_create(500)
    w = pixer_cv.wrap(orb, policy="spread:0.5")
    for _ in range(3):
        w.setMaxFeatures(w.getMaxFeatures())
    assert w.getMaxFeatures() == 250 and orb.getMaxFeatures() == 500
    w.setMaxFeatures(100)
    assert orb.getMaxFeatures() == 199 and w.getMaxFeatures() == 100


def test_source_cap_inverts_the_target():
    from pixer_cv.policies import parse_policy

    half, budget = parse_policy("spread:0.5"), parse_policy("spread:1000")
    assert [source_cap(half, n) for n in (1, 2, 250, 0)] == [1, 3, 499, 0]
    assert [half.target(c) for c in (1, 3, 499)] == [1, 2, 250]
    assert source_cap(budget, 400) == 400 and source_cap(budget, 5000) == 5000


@pytest.mark.parametrize("make,getter,cap", [
    (lambda: cv2.ORB_create(600), "getMaxFeatures", 600),
    (lambda: cv2.SIFT_create(500), "getNFeatures", 500),
    (lambda: cv2.GFTTDetector_create(300), "getMaxFeatures", 300),
    (lambda: features.create("SILK", max_keypoints=700), "getMaxFeatures", 700),
])
@pytest.mark.parametrize("policy,expect", [("auto", lambda c: c), ("spread:0.5", lambda c: (c + 1) // 2),
                                           ("spread:250", lambda c: min(250, c))])
def test_count_getters_through_the_wrapper(make, getter, cap, policy, expect):
    """Every count getter through the wrapper reports what the call returns: the cap (auto),
    ⌊c/2 + ½⌋ (spread:0.5), min(budget, c) (spread:250); the detector itself keeps its cap."""
    det = make()
    w = pixer_cv.wrap(det, policy=policy)
    assert getattr(w, getter)() == expect(cap) and getattr(det, getter)() == cap


def test_akaze_max_points_getter_through_the_wrapper():
    if not hasattr(cv2, "AKAZE_create"):
        pytest.skip("no AKAZE in this OpenCV")
    det = cv2.AKAZE_create(max_points=900)
    assert pixer_cv.wrap(det, policy="spread:0.5").getMaxPoints() == 450
    assert pixer_cv.wrap(det).getMaxPoints() == 900 == det.getMaxPoints()


def test_over_detector_lever_refreshes_only_on_change():
    orb = cv2.ORB_create(1000)
    over = OverDetector(orb, 1.5)
    first = over.lever()
    assert first.twin.getMaxFeatures() == 1500 and first.original == 1000
    assert over.lever() is first
    orb.setScaleFactor(1.5)
    second = over.lever()
    assert second is not first and second.twin.getScaleFactor() == pytest.approx(1.5)
