"""twin by hand where mutmut found the suite silent (issue #41 item 5): the probe image bit by
bit, the cloner registration, plain keys of sets and dicts, the state key's cap, is_opencv."""
from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from pixer_cv import twin
from pixer_cv.twin import clone, is_opencv, plain_key, state_key


def test_the_probe_image_is_fixed_bit_for_bit():
    """INTER_NEAREST, the 8-bit 3×3 Gaussian (bit-exact in OpenCV), filled circle and rectangle:
    the same bytes on any CPU; a probe with corners for the detectors that verify a twin."""
    img = twin._probe_image()
    assert img.shape == (160, 160) and img.dtype == np.uint8
    assert hashlib.sha256(img.tobytes()).hexdigest() == \
        "cb569d9c47fc7e5e3564a561e48a91fd4259b619e28bf780e9fcd9efbb2b4628"
    assert img[80, 80] == 255 and img[35, 40] == 0  # inside the circle / the rectangle
    assert np.array_equal(img, twin._PROBE)
    assert len(cv2.ORB_create(500).detect(img, None)) >= 100


def test_register_adds_a_cloner_only_where_the_factory_exists():
    params = (("nfeatures", "getMaxFeatures"),)
    try:
        twin._register("FakeOrb", "ORB_create", params, hidden=((), (1,)))
        c = twin.CLONERS.get("FakeOrb")
        assert c.factory is cv2.ORB_create and c.params == params and c.hidden == ((), (1,))
        twin._register("FakeDefault", "ORB_create", params)
        assert twin.CLONERS.get("FakeDefault").hidden == ((),)
        twin._register("FakeMissing", "NoSuchFactory_create", params)
        assert "FakeMissing" not in twin.CLONERS
    finally:
        for name in ("FakeOrb", "FakeDefault"):
            if name in twin.CLONERS:
                twin.CLONERS.unregister(name)


def test_plain_keys_of_sets_and_dicts_are_order_free_and_tagged():
    assert plain_key({3, 1, 2}) == ("set", ("int", 1), ("int", 2), ("int", 3))
    assert plain_key(frozenset([2, 1])) == ("frozenset", ("int", 1), ("int", 2))
    assert plain_key({"b": 1, "a": 2}) == plain_key({"a": 2, "b": 1}) == \
        ("dict", (("str", "a"), ("int", 2)), (("str", "b"), ("int", 1)))
    assert plain_key({1}) != plain_key(frozenset([1])) != plain_key((1,))
    assert plain_key({(1, 2), (0, 5)}) == ("set", ("tuple", ("int", 0), ("int", 5)), ("tuple", ("int", 1), ("int", 2)))


class _ClassCap:
    """Its cap lives on the class: only getMaxFeatures() shows a change."""

    N = 100

    def getMaxFeatures(self):
        return type(self).N


class _NoCap:
    def __init__(self):
        self.threshold = 7


def test_the_state_key_reads_get_max_features():
    d = _ClassCap()
    assert state_key(d) == ("_ClassCap", ("dict",), ("int", 100))
    _ClassCap.N = 200
    try:
        assert state_key(d) == ("_ClassCap", ("dict",), ("int", 200))
    finally:
        _ClassCap.N = 100
    assert state_key(_NoCap()) == ("_NoCap", ("dict", (("str", "threshold"), ("int", 7))), None)


def test_is_opencv_by_the_top_level_module():
    assert is_opencv(cv2.ORB_create()) and not is_opencv(_NoCap())
    fake = type("SURF", (), {"__module__": "cv2.xfeatures2d"})()
    assert is_opencv(fake)


class _Helper:
    """Not plain data, although it deep-copies fine."""

    def __init__(self):
        self.items = [1, 2]


class _HoldsHelper:
    def __init__(self):
        self.helper = _Helper()

    def getMaxFeatures(self):
        return 10


def test_state_that_is_not_plain_data_gets_no_clone_even_when_copyable():
    assert state_key(_HoldsHelper()) is None and clone(_HoldsHelper()) is None
    twin_of = clone(_NoCap())
    assert twin_of is not None and twin_of is not _NoCap and twin_of.threshold == 7
