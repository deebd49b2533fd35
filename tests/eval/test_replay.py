"""Recorded-then-replayed detection gives the same VO results as detecting again."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.data.sequences import load_sequence
from pixer_cv.eval.replay import RecordingDetector
from pixer_cv.eval.vo import run_vo


@pytest.fixture(scope="module")
def seq():
    return load_sequence("sample", max_frames=6)


def test_replay_equals_fresh_detection(seq, random_pixer):
    wrapped = lambda: pixer_cv.wrap(cv2.ORB_create(800), model=random_pixer, policy="spread:keep=0.6,pool=1,veto=0.4")  # noqa: E731
    rec = RecordingDetector(wrapped())
    first = run_vo(seq, rec, seed=0, order="featureness", estimator="prosac")
    for seed, control in ((1, None), (2, ("random", 0.5))):
        fresh = run_vo(seq, wrapped(), seed=seed, control=control)
        again = run_vo(seq, rec.replay(), seed=seed, control=control)
        assert np.array_equal(fresh.poses, again.poses) and fresh.kp_mean == again.kp_mean
        assert again.mask_area_pct == pytest.approx(fresh.mask_area_pct)
    replay = run_vo(seq, rec.replay(), seed=0, order="featureness", estimator="prosac")
    assert np.array_equal(first.poses, replay.poses)
    # a replay is charged the recorded detection time, so frame times stay comparable
    assert np.median(replay.frame_ms[1:]) >= 0.5 * np.median([c.ms for c in rec.calls[1:]])


def test_replay_refuses_other_frames(seq):
    rec = RecordingDetector(cv2.ORB_create(300))
    run_vo(seq.head(2), rec)
    rep = rec.replay()
    with pytest.raises(ValueError, match="differs"):
        rep.detectAndCompute(np.zeros((10, 10), np.uint8))
    rep = rec.replay()
    rep.detectAndCompute(seq.image(0))
    rep.detectAndCompute(seq.image(1))
    with pytest.raises(ValueError, match="only 2"):
        rep.detectAndCompute(seq.image(2))
    with pytest.raises(ValueError, match="no per-keypoint"):
        rep.keypoint_featureness([])


def test_replay_checks_frame_content_not_just_shape(seq):
    """Planted bug: a replay that checks only the shape accepts another frame of the same size."""
    import cv2

    from pixer_cv.eval.replay import RecordingDetector

    rec = RecordingDetector(cv2.ORB_create(200))
    first = seq.image(0)
    rec.detectAndCompute(first, None)
    other = seq.image(1)
    assert other.shape == first.shape
    with pytest.raises(ValueError, match="content differs"):
        rec.replay().detectAndCompute(other, None)
    kps, _ = rec.replay().detectAndCompute(first.copy(), None)   # same pixels: accepted
    assert len(kps) == len(rec.calls[0].keypoints)
