"""The position-prior control: closed-form fits, scoring, persistence, and its selection."""
from __future__ import annotations

import numpy as np
import pytest

from pixer_cv.data.utility_labels import FrameLabels
from pixer_cv.eval.position_prior import PositionPrior


def _frame(points, labels, shape=(100, 200)):
    pts = np.asarray(points, np.float32)
    n = len(pts)
    return FrameLabels(0, pts, np.zeros(n, np.float32), np.zeros(n, np.float32), np.zeros(n, np.int32),
                       np.asarray(labels, np.int8).reshape(n, -1), np.zeros(1, np.int32), shape)


def test_fit_closed_form_with_smoothing():
    """2 × 1 cells (left / right half of a 200-px-wide image): left 3 of 4 correct, right 0 of 2
    (the −1 is ignored) → (3 + 1) / (4 + 2) = 2/3 and (0 + 1) / (2 + 2) = 1/4."""
    f = _frame([[10, 10], [20, 50], [90, 90], [99.9, 5], [100, 10], [150, 50], [190, 90]],
               [1, 1, 1, 0, 0, 0, -1])
    prior = PositionPrior.fit([f], bins=(2, 1), alpha=1.0)
    assert prior.table.shape == (1, 2) and prior.bins == (2, 1)
    assert prior.table[0, 0] == pytest.approx(2 / 3) and prior.table[0, 1] == pytest.approx(1 / 4)
    # x = 100 is the first pixel of the right cell; points past the border clip to the last cell
    assert prior.score(np.array([[99.9, 0], [100, 0], [500, 300], [-5, -5]]), (100, 200)).tolist() == \
        pytest.approx([2 / 3, 1 / 4, 1 / 4, 2 / 3])
    raw = PositionPrior.fit([f], bins=(2, 1), alpha=0.0)  # no smoothing: the plain shares
    assert raw.table.tolist() == [[0.75, 0.0]]


def test_prior_scales_with_the_image_size():
    f = _frame([[10, 10], [190, 90]], [1, 0])
    prior = PositionPrior.fit([f], bins=(2, 2), alpha=0.0)
    # the same normalised position in an image twice the size gets the same prior
    assert prior.score(np.array([[20, 20]]), (200, 400))[0] == prior.score(np.array([[10, 10]]), (100, 200))[0] == 1.0


def test_save_load_and_bad_input(tmp_path):
    prior = PositionPrior.fit([_frame([[1, 1], [150, 80]], [1, 0])], bins=(4, 2))
    prior.save(tmp_path / "p.json")
    back = PositionPrior.load(tmp_path / "p.json")
    assert np.array_equal(back.table, prior.table) and back.alpha == prior.alpha
    (tmp_path / "bad.json").write_text('{"table": [[2.0]]}')
    with pytest.raises(ValueError, match="not a position prior"):
        PositionPrior.load(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="no labelled"):
        PositionPrior.fit([_frame([[1, 1]], [-1])])
    with pytest.raises(ValueError):
        PositionPrior.fit([_frame([[1, 1]], [1])], bins=(0, 2))


def test_match_quality_adds_the_position_prior_selection(kitti_frame, ramp_pixer):
    """The control keeps the policy's count: it vetoes the ⌈0.2·N⌉ lowest-prior keypoints, then
    the response ranks the rest over the grid. With a prior of 1 on the left half and 0 on the
    right, the 200 vetoed are right-half keypoints, so at most (right − 200) of them are kept."""
    import cv2

    from pixer_cv.eval import match_quality as mq
    from pixer_cv.policies import Spread

    prior = PositionPrior(np.array([[1.0, 0.0]]))
    frame = mq.detect_scored(cv2.ORB_create(1000), ramp_pixer, kitti_frame)
    sel = mq.select_all(frame, Spread(keep=0.5, pool=1), 0.7, np.random.default_rng(0),
                        kitti_frame.shape, prior=prior)
    pp = sel["position-prior"]
    assert len(pp) == len(sel["pixer"]) == 500 and len(frame.points) == 1000
    right = frame.points[:, 0] >= kitti_frame.shape[1] / 2
    assert 200 < right.sum() and right[pp].sum() <= right.sum() - 200
    # the weakest right-half keypoints are the vetoed ones: none of them is kept
    weakest = np.flatnonzero(right)[np.argsort(frame.responses[right], kind="stable")[:200]]
    assert not np.isin(weakest, pp).any()
