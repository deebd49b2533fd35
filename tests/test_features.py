"""Feature-type registry: hand-crafted types need only OpenCV; learned ones import their own
module on first use, and a missing dependency surfaces as the real ImportError."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from pixer_cv import features

BLOCK_TORCH = textwrap.dedent("""
    import sys, importlib.abc
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "torch" or name.startswith("torch."):
                raise ImportError("torch is blocked in this test")
    sys.meta_path.insert(0, Block())
""")


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK_TORCH + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=120)


def test_available_and_typos_need_no_torch():
    res = _run("""
        import pixer_cv
        names = pixer_cv.available()
        assert {"ORB", "SIFT", "FAST", "GFTT", "SILK", "XFEAT", "ALIKED", "DISK", "SUPERPOINT"} <= set(names), names
        assert pixer_cv.create("ORB").descriptorSize() == 32
        try:
            pixer_cv.create("ORBB")
        except ValueError as exc:
            assert "unknown feature type 'ORBB'" in str(exc) and "SILK" in str(exc), exc
        else:
            raise SystemExit("no error for a typo")
        assert "torch" not in sys.modules
        # a learned type whose dependency is missing: the real ImportError, every time
        for _ in range(2):
            try:
                pixer_cv.create("SILK")
            except ImportError as exc:
                assert "torch" in str(exc), exc
            else:
                raise SystemExit("SILK without torch did not raise ImportError")
        print("ok")
    """)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stderr[-2000:]


def test_create_is_case_insensitive_and_checks_names():
    assert features.create("orb", nfeatures=100).getMaxFeatures() == 100
    with pytest.raises(TypeError):
        features.create(3)
    assert features.HANDCRAFTED == ("ORB", "SIFT", "BRISK", "FAST", "GFTT")


def test_detector_specs_configure_a_budget():
    """``NAME[:key=number]...`` (issue #40: detectors configured for 150/300/600 keypoints)."""
    assert features.parse_spec("ORB") == ("ORB", {})
    assert features.parse_spec("orb:nfeatures=300") == ("orb", {"nfeatures": 300})
    assert features.parse_spec("FAST:threshold=35:nfeatures=600") == ("FAST", {"threshold": 35, "nfeatures": 600})
    assert features.parse_spec("SIFT:contrastThreshold=0.05") == ("SIFT", {"contrastThreshold": 0.05})
    assert features.create_spec("ORB:nfeatures=150").getMaxFeatures() == 150
    assert features.create_spec("GFTT:nfeatures=300").detector.getMaxFeatures() == 300
    for bad in ("NOPE:nfeatures=3", "ORB:nfeatures", "ORB:nfeatures=x", "ORB:=3", "ORB:n=1:n=2", "ORB:n=inf"):
        with pytest.raises(ValueError):
            features.parse_spec(bad)
