"""The drop-in count contract: wrap(det) returns the bare detector's count, chosen better."""
from __future__ import annotations

import cv2
import pytest

import pixer_cv
from pixer_cv import features
from pixer_cv.data.sequences import load_sequence, sample_path
from pixer_cv.wrapper import FeaturenessDetector

DETECTORS = ["ORB", "SIFT", "BRISK", "FAST", "GFTT"]


@pytest.fixture(scope="module")
def model():
    return pixer_cv.Pixer.from_pretrained()


@pytest.fixture(scope="module")
def frames():
    seq = load_sequence(sample_path())
    return [seq.image(i) for i in (0, 17, 34)]


@pytest.mark.parametrize("name", DETECTORS)
def test_default_returns_the_bare_count_on_every_frame(model, frames, name):
    if name == "BRISK" and not hasattr(cv2, "BRISK_create"):
        pytest.skip("no BRISK in this OpenCV")
    bare, wrapped = features.create(name), pixer_cv.wrap(features.create(name), model=model)
    for img in frames:
        kb, _ = bare.detectAndCompute(img, None)
        kw, dw = wrapped.detectAndCompute(img, None)
        assert abs(len(kw) - len(kb)) <= 0.05 * len(kb)
        assert dw.shape[0] == len(kw)
        assert wrapped.last_counts[1] == len(kb) < wrapped.last_counts[0]


def test_default_replaces_keypoints_with_other_candidates(model, frames):
    """≥ 20 % of what the default returns are candidates the bare detector did not return."""
    orb, w = cv2.ORB_create(2000), pixer_cv.wrap(cv2.ORB_create(2000), model=model)
    kb = {(round(k.pt[0], 2), round(k.pt[1], 2)) for k in orb.detect(frames[0], None)}
    kw = [(round(k.pt[0], 2), round(k.pt[1], 2)) for k in w.detect(frames[0], None)]
    new = sum(p not in kb for p in kw) / len(kw)
    assert new >= 0.20


def test_configured_count_getters_report_what_the_call_returns(model, frames):
    w = pixer_cv.wrap(cv2.ORB_create(1000), model=model)
    assert w.getMaxFeatures() == 1000 == len(w.detect(frames[0], None))
    half = pixer_cv.wrap(cv2.ORB_create(1000), model=model, policy="spread:0.5,pool=1")
    assert half.getMaxFeatures() == 500 == len(half.detect(frames[0], None))
    budget = pixer_cv.wrap(cv2.ORB_create(1000), model=model, policy="spread:300")
    assert budget.getMaxFeatures() == 300 == len(budget.detect(frames[0], None))
    w.setMaxFeatures(600)  # forwarded to the wrapped detector
    assert w.detector.getMaxFeatures() == 600 == w.getMaxFeatures() == len(w.detect(frames[0], None))
    g = pixer_cv.wrap(cv2.GFTTDetector_create(maxCorners=400), model=model)
    assert g.getMaxFeatures() == 400


def test_isinstance_feature2d_and_every_base_method_is_forwarded(model, frames):
    orb = cv2.ORB_create(300)
    w = pixer_cv.wrap(orb, model=model)
    assert isinstance(w, cv2.Feature2D) and isinstance(w, FeaturenessDetector)
    assert type(w) is FeaturenessDetector
    base = [n for n in dir(cv2.Feature2D) if not n.startswith("_")]
    for name in base:  # none may fall through to the (unusable) C++ base object
        assert name in vars(FeaturenessDetector), name
    assert w.empty() == orb.empty() and w.descriptorSize() == 32 and w.defaultNorm() == cv2.NORM_HAMMING
    assert w.getDefaultName().startswith("PIXER.")


def test_client_klt_loop_redetects_about_as_often_as_bare(model):
    """KLT client code: track, re-detect (replacing the tracks) below 1500. Measured on the 35
    sample frames: bare FAST-25 re-detects 2×, the default 3–4× (its extra candidates are weaker
    corners, tracked a little less long), the old halving default 21× (it starts at ~1,790)."""
    seq = load_sequence(sample_path())
    imgs = [seq.image(i) for i in range(len(seq))]

    def redetections(det):
        pts = cv2.KeyPoint_convert(det.detect(imgs[0], None)).reshape(-1, 1, 2)
        count = 0
        for a, b in zip(imgs, imgs[1:]):
            nxt, st, _ = cv2.calcOpticalFlowPyrLK(a, b, pts, None, winSize=(21, 21))
            pts = nxt[st.ravel() == 1].reshape(-1, 1, 2)
            if len(pts) < 1500:
                pts = cv2.KeyPoint_convert(det.detect(b, None)).reshape(-1, 1, 2)
                count += 1
        return count

    bare = redetections(cv2.FastFeatureDetector_create(25, True))
    wrapped = redetections(pixer_cv.wrap(cv2.FastFeatureDetector_create(25, True), model=model))
    halved = redetections(pixer_cv.wrap(cv2.FastFeatureDetector_create(25, True), model=model,
                                        policy="spread:0.5,pool=1"))
    assert wrapped <= 2 * bare and halved >= 4 * wrapped


def test_client_best_300_matches_never_short(model, frames):
    """Matching client code: cross-check, sort, take the 300 best — it indexes the 300th."""
    def n_matches(det):
        (_, d1), (_, d2) = det.detectAndCompute(frames[0], None), det.detectAndCompute(frames[1], None)
        return len(cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d1, d2))

    seq = load_sequence(sample_path())
    frames = [seq.image(0), seq.image(1)]
    bare = n_matches(cv2.ORB_create(1000, fastThreshold=2))
    wrapped = n_matches(pixer_cv.wrap(cv2.ORB_create(1000, fastThreshold=2), model=model))
    assert bare >= 300 and wrapped >= 300
