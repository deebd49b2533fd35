"""Fuzzing the public entry points with hypothesis: every input either gives a correct result
or raises ValueError/TypeError whose message names the argument. (A longer run, in a subprocess
so that a segfault is counted, lives in the slow suite.)"""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pixer_cv
from pixer_cv import features
from pixer_cv.runtime.preprocess import pixel_index

DTYPES = [np.uint8, np.uint16, np.int32, np.float32, np.float64, np.bool_]
SHAPES = [(0, 0), (1, 1), (31, 31), (40, 57), (40, 57, 1), (40, 57, 3), (40, 57, 4), (2, 3, 8, 8), (64,)]
DETECTORS = ["ORB", "SIFT", "FAST_RAW", "GFTT_RAW"] + (["BRISK"] if hasattr(cv2, "BRISK_create") else [])
NAMES = ("image", "mask", "p_t", "sigma_t", "images")


@st.composite
def images(draw):
    dtype = draw(st.sampled_from(DTYPES))
    shape = draw(st.sampled_from(SHAPES))
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    if np.dtype(dtype).kind == "f":
        img = rng.random(shape).astype(dtype)
        special = draw(st.sampled_from([None, np.nan, np.inf, 2.0, -1.0]))
        if special is not None and img.size:
            img.flat[0] = special
    elif dtype == np.bool_:
        img = rng.random(shape) > 0.5
    else:
        img = rng.integers(0, np.iinfo(dtype).max, shape, dtype=dtype)
    view = draw(st.sampled_from(["plain", "flip", "stride", "readonly"]))
    if view == "flip" and img.ndim >= 2:
        img = img[::-1]
    elif view == "stride" and img.ndim >= 2:
        img = np.repeat(img, 2, axis=1)[:, ::2]
    elif view == "readonly":
        img.setflags(write=False)
    return img


@st.composite
def masks(draw, image):
    kind = draw(st.sampled_from(["none", "ok", "bool", "01", "float", "wrong_size", "3d", "list"]))
    hw = image.shape[:2] if image.ndim >= 2 else (1, 1)
    if kind == "none":
        return None
    m = (np.random.default_rng(0).random(hw) > 0.3)
    return {"ok": m.astype(np.uint8) * 255, "bool": m, "01": m.astype(np.uint8),
            "float": m.astype(np.float32), "wrong_size": np.full((hw[0] + 1, hw[1]), 255, np.uint8),
            "3d": np.stack([m] * 2, -1).astype(np.uint8), "list": m.tolist()}[kind]


def _expected_keep(mask, hw):
    if mask is None:
        return np.full(hw, 255, np.uint8)
    return (np.asarray(mask) > 0).astype(np.uint8) * 255


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data(), name=st.sampled_from(DETECTORS), mode=st.sampled_from(["filter", "mask"]),
       p_t=st.sampled_from([0.0, 0.5, 1.0]), sigma_t=st.sampled_from([0.0, 0.3, 1.0]))
def test_wrapped_detectors_never_crash_or_escape(data, name, mode, p_t, sigma_t, ramp_pixer):
    img = data.draw(images())
    mask = data.draw(masks(img))
    det = pixer_cv.wrap(features.create(name), mode=mode, p_t=p_t, sigma_t=sigma_t, model=ramp_pixer)
    try:
        kps = det.detect(img, mask)
    except (ValueError, TypeError) as exc:
        assert any(n in str(exc) for n in NAMES), str(exc)
        return
    assert isinstance(kps, tuple) and all(isinstance(k, cv2.KeyPoint) for k in kps)
    if kps:
        allowed = cv2.bitwise_and(det.last_featureness.mask, _expected_keep(mask, img.shape[:2]))
        r, c = pixel_index(np.array([k.pt for k in kps]), allowed.shape)
        assert (allowed[r, c] > 0).all()


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(img=images(), p_t=st.one_of(st.floats(-1, 2), st.just(float("nan"))),
       sigma_t=st.one_of(st.floats(-1, 2), st.just(float("nan"))))
def test_featureness_never_crashes(img, p_t, sigma_t, random_pixer):
    try:
        from pixer_cv.policies import Fixed, apply_policy

        f = apply_policy(Fixed(p_t, sigma_t), random_pixer.featureness(img))
    except (ValueError, TypeError) as exc:
        assert any(n in str(exc) for n in NAMES), str(exc)
        return
    assert 0 <= p_t <= 1 and 0 <= sigma_t <= 1
    assert f.mask.shape == img.shape[:2] and f.prob.dtype == np.float32
    assert np.isfinite(f.prob).all() and np.isfinite(f.uncertainty).all()


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(xy=st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=0, max_size=30))
def test_compute_with_keypoints_outside_the_image(xy, camera, random_pixer):
    det = pixer_cv.wrap(cv2.ORB_create(), model=random_pixer)
    kps = [cv2.KeyPoint(float(x), float(y), 31.0) for x, y in xy]
    out_kps, desc = det.compute(camera, kps)
    assert desc is None or len(desc) == len(out_kps)
    assert all(0 <= k.pt[0] < 512 and 0 <= k.pt[1] < 512 for k in out_kps)
    prob, unc = det.keypoint_featureness(kps, random_pixer.featureness(camera))
    assert prob.shape == (len(kps),)


@pytest.mark.slow
def test_long_fuzz_in_subprocess_counts_crashes(tmp_path):
    """≥ 1,000 examples in a subprocess: a segfault would show as a negative return code."""
    import subprocess
    import sys

    code = f"""
import sys, numpy as np, cv2, torch
sys.path.insert(0, {str(__file__).rsplit('/', 1)[0]!r})
import pixer_cv
from pixer_cv import features
from test_fuzz import DTYPES, SHAPES, DETECTORS, NAMES
torch.set_num_threads(1)
rng = np.random.default_rng(0)
pix = pixer_cv.Pixer()
n = errors = silent = 0
for i in range(1200):
    dtype = DTYPES[rng.integers(len(DTYPES))]; shape = SHAPES[rng.integers(len(SHAPES))]
    img = (rng.random(shape) * (255 if np.dtype(dtype).kind in 'ui' else 1)).astype(dtype)
    det = pixer_cv.wrap(features.create(DETECTORS[i % len(DETECTORS)]), mode=['filter','mask'][i % 2],
                        sigma_t=float(rng.random()), model=pix)
    try:
        kps = det.detect(img, None)
        if kps:
            from pixer_cv.runtime.preprocess import pixel_index
            r, c = pixel_index(np.array([k.pt for k in kps]), img.shape[:2])
            silent += int((det.last_featureness.mask[r, c] == 0).any())
    except (ValueError, TypeError) as e:
        errors += 1
        assert any(x in str(e) for x in NAMES), str(e)
    n += 1
print(n, errors, silent)
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0, res.stderr[-2000:]
    n, errors, silent = map(int, res.stdout.split())
    assert n == 1200 and silent == 0
