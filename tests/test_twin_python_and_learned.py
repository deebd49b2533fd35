"""Issue #33 items 4-5: learned adapters the wrapper leaves alone (one network run per wrapped
call however the adapter was made; the caller's own calls unchanged; deep copies work) and
Python detectors whose state lives in containers (never a stale twin, never a write)."""
from __future__ import annotations

import copy
import warnings

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv import features
from pixer_cv.overdetect import OverDetector
from pixer_cv.twin import clone, plain_key, state_key


def _learned(name):
    try:
        return features.create(name)
    except ImportError as exc:
        pytest.skip(f"{name} not installed: {exc}")


@pytest.mark.parametrize("name", ["SILK", "XFEAT"])
def test_one_network_run_per_wrapped_call_without_a_warm_up(name, kitti_frame, camera, monkeypatch):
    det = _learned(name)  # fresh: never called before wrap()
    runs = []
    original = type(det)._compute_dense
    monkeypatch.setattr(type(det), "_compute_dense", lambda self, g: runs.append(1) or original(self, g))
    w = pixer_cv.wrap(det)
    w.detectAndCompute(kitti_frame, None)
    assert len(runs) == 1
    w.detect(camera)
    assert len(runs) == 2
    det.detectAndCompute(camera, None)  # the caller's own call on the same image: cached
    assert len(runs) == 2


@pytest.mark.parametrize("name", ["SILK", "XFEAT"])
def test_the_callers_calls_equal_a_fresh_adapters_after_wrapped_calls(name, kitti_frame, camera):
    """KITTI's 1241×376 is no multiple of 32: XFEAT's descriptor frame differs from the
    image's, which a per-instance scale left stale when a twin filled the shared cache (the
    caller's own first call, on the 512×512 camera, made that cache shared)."""
    det = _learned(name)
    det.detect(camera)
    w = pixer_cv.wrap(det)
    for img in (camera, kitti_frame, camera, kitti_frame):
        w.detectAndCompute(img, None)
    mine_k, mine_d = det.detectAndCompute(kitti_frame, None)
    fresh_k, fresh_d = _learned(name).detectAndCompute(kitti_frame, None)
    assert [k.pt for k in mine_k] == [k.pt for k in fresh_k]
    assert [k.response for k in mine_k] == [k.response for k in fresh_k]
    assert np.array_equal(mine_d, fresh_d)
    assert det.getMaxFeatures() == 2000 and det.nms_radius == fresh_nms(name)


def fresh_nms(name):
    return _learned(name).nms_radius


@pytest.mark.parametrize("name", ["SILK", "XFEAT"])
def test_deep_copies_of_wrapped_learned_detectors(name, kitti_frame):
    det = _learned(name)
    w = pixer_cv.wrap(det)
    d = copy.deepcopy(w)
    assert d.detector is not det and d.detector._cache_box is not det._cache_box
    kw, dw = w.detectAndCompute(kitti_frame, None)
    kd, dd = d.detectAndCompute(kitti_frame, None)
    assert [k.pt for k in kw] == [k.pt for k in kd] and np.array_equal(dw, dd)
    d.detector.setMaxFeatures(500)
    assert det.getMaxFeatures() == 2000


class _DictThreshold:
    """A user's FAST-like detector: its parameters live in a dict; setMaxFeatures records
    every call it gets, on this object."""

    def __init__(self, threshold=200, cap=500):
        self.params = {"threshold": threshold, "cap": cap}
        self.setter_calls = []

    def detect(self, image, mask=None):
        kps = cv2.FastFeatureDetector_create(self.params["threshold"] // 10).detect(image, mask)
        kps = sorted(kps, key=lambda k: -k.response)[: self.params["cap"]]
        return tuple(kps)

    def getMaxFeatures(self):
        return self.params["cap"]

    def setMaxFeatures(self, n):
        self.setter_calls.append(n)
        self.params["cap"] = int(n)


def test_a_parameter_in_a_dict_is_seen_and_never_written(kitti_frame):
    user = _DictThreshold()
    w = pixer_cv.wrap(user)
    assert len(w.detect(kitti_frame)) == len(user.detect(kitti_frame)) == 500
    user.params["threshold"] = 1500  # fewer corners than the cap now
    bare = len(user.detect(kitti_frame))
    assert bare < 500
    assert len(w.detect(kitti_frame)) == bare  # a new twin: not the stale one's 500
    assert user.setter_calls == [] and user.params["cap"] == 500


def test_plain_key_by_hand():
    assert plain_key({"b": [1, 2.5], "a": None}) == ("dict", (("str", "a"), ("NoneType", None)),
                                                     (("str", "b"), ("list", ("int", 1), ("float", 2.5))))
    assert plain_key((True,)) != plain_key((1,))  # a bool is not the int 1
    assert plain_key(np.array([1, 2], np.uint8)) == ("ndarray", "|u1", (2,), b"\x01\x02")
    with pytest.raises(Exception, match="ORB"):
        plain_key([cv2.ORB_create()])


class _HoldsOpenCV:
    """State that is not plain data: an OpenCV detector inside."""

    def __init__(self):
        self.orb = cv2.ORB_create(300)

    def detect(self, image, mask=None):
        return tuple(self.orb.detect(image, mask))

    def getMaxFeatures(self):
        return self.orb.getMaxFeatures()

    def setMaxFeatures(self, n):
        self.orb.setMaxFeatures(n)


def test_state_that_cannot_be_keyed_gets_no_lever_and_the_warning(kitti_frame):
    import pixer_cv.wrapper as wrapper_mod

    user = _HoldsOpenCV()
    assert state_key(user) is None and clone(user) is None
    assert OverDetector(user, 1.5).lever() is None
    wrapper_mod._WARNED.discard("_HoldsOpenCV")
    with pytest.warns(UserWarning, match="no over-detection lever"):
        w = pixer_cv.wrap(user)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert len(w.detect(kitti_frame)) == 300 and user.getMaxFeatures() == 300


class _NumpyScalars:
    """A user's detector whose cap and threshold are numpy scalars (read from a config array)."""

    def __init__(self):
        self.cap = np.int64(400)
        self.threshold = np.float32(20.0)

    def detect(self, image, mask=None):
        kps = cv2.FastFeatureDetector_create(int(self.threshold)).detect(image, mask)
        return tuple(sorted(kps, key=lambda k: -k.response)[: int(self.cap)])

    def getMaxFeatures(self):
        return self.cap

    def setMaxFeatures(self, n):
        self.cap = np.int64(n)


def test_numpy_scalars_are_plain_data_and_get_a_lever(kitti_frame):
    assert plain_key(np.int64(500)) == ("numpy", "<i8", np.int64(500).tobytes())
    assert plain_key(np.float32(2.5)) == ("numpy", "<f4", np.float32(2.5).tobytes())
    assert plain_key(np.int64(3)) != plain_key(np.int32(3)) != plain_key(3)
    assert plain_key(np.bool_(True)) == ("numpy", "|b1", b"\x01")
    user = _NumpyScalars()
    assert state_key(user) is not None
    over = OverDetector(user, 1.5)
    assert over.lever() is not None
    w = pixer_cv.wrap(user)
    kps = w.detect(kitti_frame)
    assert len(kps) == 400 and user.cap == np.int64(400) and type(user.cap) is np.int64
    bare = {(k.pt, k.response) for k in user.detect(kitti_frame)}
    assert len({(k.pt, k.response) for k in kps} - bare) > 0  # chosen from more candidates
