"""wrap(): parity with bare cv2 detectors, no-escape property, cv2 contract, input errors."""
from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv import features
from pixer_cv.runtime.preprocess import pixel_index

_BRISK = pytest.param("BRISK", marks=pytest.mark.skipif(
    not hasattr(cv2, "BRISK_create"), reason=f"OpenCV {cv2.__version__} has no BRISK (5.x main wheel)"))
DESCRIBING = ["ORB", "SIFT", _BRISK]
DETECT_ONLY = ["FAST_RAW", "GFTT_RAW"]
ALL = DESCRIBING + DETECT_ONLY
MODES = ["filter", "mask"]


def kp_tuple(kps):
    return [(k.pt, k.size, k.angle, k.response, k.octave, k.class_id) for k in kps]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", DESCRIBING)
def test_parity_detect_and_compute(name, mode, camera, random_pixer):
    bare = features.create(name)
    wrapped = pixer_cv.wrap(features.create(name), mode=mode, p_t=0.0, sigma_t=1.0, model=random_pixer)
    k0, d0 = bare.detectAndCompute(camera, None)
    k1, d1 = wrapped.detectAndCompute(camera, None)
    assert len(k0) > 50
    assert kp_tuple(k1) == kp_tuple(k0)
    assert d1.dtype == d0.dtype and np.array_equal(d1, d0)
    k2, d2 = wrapped.compute(camera, k0)
    assert np.array_equal(d2, bare.compute(camera, k0)[1])


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ALL)
def test_parity_detect(name, mode, camera, random_pixer):
    bare = features.create(name)
    wrapped = pixer_cv.wrap(features.create(name), mode=mode, p_t=0.0, sigma_t=1.0, model=random_pixer)
    assert kp_tuple(wrapped.detect(camera)) == kp_tuple(bare.detect(camera))
    user = np.zeros(camera.shape, np.uint8)
    user[100:400, 50:300] = 255
    assert kp_tuple(wrapped.detect(camera, user)) == kp_tuple(bare.detect(camera, user))


@pytest.mark.parametrize("name", DETECT_ONLY)
def test_detect_only_compute_raises_like_cv2(name, camera, random_pixer):
    bare, wrapped = features.create(name), pixer_cv.wrap(features.create(name), model=random_pixer)
    kps = bare.detect(camera)
    with pytest.raises(cv2.error):
        bare.compute(camera, kps)
    with pytest.raises(cv2.error):
        wrapped.compute(camera, kps)


def _escapes(kps, allowed):
    if not kps:
        return 0
    rows, cols = pixel_index(np.array([k.pt for k in kps]), allowed.shape)
    return int((allowed[rows, cols] == 0).sum())


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ALL)
def test_no_keypoint_escapes_featureness_or_user_mask(name, mode, camera, ramp_pixer):
    wrapped = pixer_cv.wrap(features.create(name), mode=mode, p_t=0.4, sigma_t=0.8, model=ramp_pixer)
    user = np.full(camera.shape, 255, np.uint8)
    user[::64] = 0                    # thin stripes
    user[:, 200:260] = 0
    kps = wrapped.detect(camera, user)
    feat = wrapped.last_featureness
    assert 0.3 < feat.keep_fraction < 0.6
    assert len(kps) > 20
    assert _escapes(kps, feat.mask) == 0
    assert _escapes(kps, user) == 0
    bare = features.create(name).detect(camera, user)
    assert len(kps) < len(bare)       # it did drop something
    if name not in DETECT_ONLY:
        k2, d2 = wrapped.detectAndCompute(camera, user)
        assert _escapes(k2, feat.mask) == 0 and _escapes(k2, user) == 0
        assert d2 is not None and len(d2) == len(k2)


def test_filter_mode_keeps_exactly_the_bare_keypoints_inside_f(camera, ramp_pixer):
    wrapped = pixer_cv.wrap(cv2.ORB_create(1000), p_t=0.5, sigma_t=1.0, model=ramp_pixer)
    k0, d0 = cv2.ORB_create(1000).detectAndCompute(camera, None)
    k1, d1 = wrapped.detectAndCompute(camera, None)
    rows, cols = pixel_index(np.array([k.pt for k in k0]), camera.shape)
    inside = wrapped.last_featureness.mask[rows, cols] > 0
    assert kp_tuple(k1) == kp_tuple([k for k, i in zip(k0, inside) if i])
    assert np.array_equal(d1, d0[inside])


def test_contract_types_and_surface(camera, astronaut_bgr, random_pixer):
    orb = cv2.ORB_create(500)
    w = pixer_cv.wrap(cv2.ORB_create(500), model=random_pixer, sigma_t=1.0)
    kps, desc = w.detectAndCompute(astronaut_bgr, None)
    assert isinstance(kps, tuple) and all(isinstance(k, cv2.KeyPoint) for k in kps)
    assert desc.dtype == np.uint8 and desc.shape == (len(kps), 32)
    assert w.descriptorSize() == orb.descriptorSize() == 32
    assert w.descriptorType() == orb.descriptorType()
    assert w.defaultNorm() == orb.defaultNorm() == cv2.NORM_HAMMING
    assert w.getDefaultName() == "PIXER." + orb.getDefaultName()
    assert w.empty() == orb.empty()
    w.setMaxFeatures(123)                       # forwarded setter / getter
    assert w.getMaxFeatures() == 123 and w.detector.getMaxFeatures() == 123
    with pytest.raises(AttributeError):
        w.no_such_method()


def test_empty_image_and_all_dropped(random_pixer, ramp_pixer, camera):
    w = pixer_cv.wrap(cv2.ORB_create(), model=random_pixer)
    assert w.detect(np.zeros((0, 0), np.uint8)) == ()
    assert w.detectAndCompute(np.zeros((0, 0), np.uint8), None) == ((), None)
    none_kept = pixer_cv.wrap(cv2.ORB_create(), model=ramp_pixer, p_t=1.0, sigma_t=0.0)
    for mode_det in (none_kept,):
        kps, desc = mode_det.detectAndCompute(camera, None)
        assert kps == () and desc is None


def test_batch_forms_match_single_calls(camera, astronaut_bgr, ramp_pixer):
    w = pixer_cv.wrap(cv2.ORB_create(300), model=ramp_pixer, p_t=0.3, sigma_t=0.9)
    grey = cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2GRAY)
    batch = w.detect([camera, grey])
    assert isinstance(batch, list) and len(batch) == 2
    assert kp_tuple(batch[0]) == kp_tuple(w.detect(camera))
    assert kp_tuple(batch[1]) == kp_tuple(w.detect(grey))
    with pytest.raises(ValueError, match="masks"):
        w.detect([camera, grey], [None])


def test_keypoint_featureness_values(camera, ramp_pixer):
    w = pixer_cv.wrap(cv2.ORB_create(300), model=ramp_pixer, p_t=0.0, sigma_t=1.0)
    kps = w.detect(camera)
    prob, unc = w.keypoint_featureness(kps)
    xs = np.array([k.pt[0] for k in kps])
    assert prob.shape == (len(kps),) and prob.dtype == np.float32
    np.testing.assert_allclose(prob, np.clip(np.floor(xs + 0.5), 0, 511) / 511, atol=1e-5)
    assert ((unc >= 0) & (unc <= 1)).all()


@pytest.mark.parametrize("mode", MODES)
def test_mask_errors_and_conversions(mode, camera, ramp_pixer):
    w = pixer_cv.wrap(cv2.ORB_create(500), mode=mode, model=ramp_pixer, p_t=0.2, sigma_t=1.0)
    with pytest.raises(ValueError, match="mask has shape"):
        w.detect(camera, np.full((100, 100), 255, np.uint8))
    with pytest.raises(TypeError, match="mask dtype"):
        w.detect(camera, np.ones(camera.shape, np.float32))
    with pytest.raises(TypeError, match="mask must be"):
        w.detect(camera, [[1]])
    boolean = np.zeros(camera.shape, bool)
    boolean[:, :256] = True
    zero_one = boolean.astype(np.uint8)
    a, b = w.detect(camera, boolean), w.detect(camera, zero_one * 255)
    c = w.detect(camera, zero_one)
    assert kp_tuple(a) == kp_tuple(b) == kp_tuple(c) and len(a) > 10
    assert all(k.pt[0] < 256 for k in a)


def test_bad_arguments(random_pixer, camera):
    with pytest.raises(ValueError, match="p_t"):
        pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, p_t=1.5)
    with pytest.raises(ValueError, match="sigma_t"):
        pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, sigma_t=-0.1)
    with pytest.raises(ValueError, match="unknown mode"):
        pixer_cv.wrap(cv2.ORB_create(), model=random_pixer, mode="maks")
    with pytest.raises(TypeError, match="Feature2D-like"):
        pixer_cv.wrap(object(), model=random_pixer)
    with pytest.raises(TypeError, match="model"):
        pixer_cv.wrap(cv2.ORB_create(), model="default")
    w = pixer_cv.wrap(cv2.ORB_create(), model=random_pixer)
    with pytest.raises(TypeError, match="image"):
        w.detect("not an image")
    with pytest.raises(ValueError, match="image"):
        w.detect(np.zeros((4, 4, 4, 4), np.uint8))
    with pytest.raises(AttributeError, match="read-only"):
        w.p_t = 0.3


def test_two_threads_match_sequential(camera, kitti_frame, ramp_pixer):
    w = pixer_cv.wrap(cv2.ORB_create(500), model=ramp_pixer, p_t=0.3, sigma_t=0.9)
    images = [camera, kitti_frame] * 3
    expected = [kp_tuple(w.detect(img)) for img in images]
    results = [None] * len(images)

    def work(idx):
        for i in idx:
            results[i] = kp_tuple(w.detect(images[i]))

    threads = [threading.Thread(target=work, args=(range(k, len(images), 2),)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == expected


def test_import_has_no_side_effects():
    import subprocess
    import sys

    code = ("import sys, pixer_cv; assert 'torch' not in sys.modules, 'torch imported'; "
            "import cv2; d = pixer_cv.wrap; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_opencv5_missing_brisk_gives_a_clear_message(monkeypatch):
    """OpenCV 5.x moved BRISK/AKAZE out of the main wheel: create() must say so, not crash."""
    monkeypatch.delattr(cv2, "BRISK_create", raising=False)
    with pytest.raises(ValueError, match="opencv-python-headless<5"):
        features.create("BRISK")


def test_concurrent_filter_matches_sequential(kitti_frame, random_pixer):
    """The network running in a worker thread changes timing only, not results."""
    from pixer_cv import policies

    pol = policies.Spread(keep=0.5, pool=1, veto=0.5)
    a = pixer_cv.wrap(cv2.ORB_create(1000), model=random_pixer, policy=pol)
    b = pixer_cv.wrap(cv2.ORB_create(1000), model=random_pixer, policy=pol, concurrent=False)
    ka, da = a.detectAndCompute(kitti_frame, None)
    kb, db = b.detectAndCompute(kitti_frame, None)
    assert len(ka) == len(kb) == round(0.5 * len(cv2.ORB_create(1000).detect(kitti_frame)))
    assert [k.pt for k in ka] == [k.pt for k in kb] and np.array_equal(da, db)
    assert a.last_featureness is not None  # stored for the calling thread, not the worker
    assert np.array_equal(a.last_featureness.prob, b.last_featureness.prob)
    assert [k.pt for k in a.detect(kitti_frame)] == [k.pt for k in b.detect(kitti_frame)]
