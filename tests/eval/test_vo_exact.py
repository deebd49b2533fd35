"""Exact correspondence filtering of the matching VO front-end (issue #23): each frame's
keep-mask is tested on that frame's own points, by the pixel rule (row, col) =
(floor(y + 0.5), floor(x + 0.5)), with masks that differ between the two frames."""
from __future__ import annotations

import cv2
import numpy as np

from pixer_cv.eval.core import VOConfig
from pixer_cv.eval.vo import FrameFeatures, correspondences

# Match i pairs current point CUR[i] with reference point REF[i] (one-hot descriptors).
# Current mask: columns 0..4 (x < 4.5); reference mask: rows 0..4 (y < 4.5). 10 × 10 images.
CUR = np.array([[1, 1], [1, 8], [2, 2], [4.49, 3], [4.5, 3], [3, 3]], float)
REF = np.array([[1, 1], [8, 1], [2, 8], [3, 4.49], [3, 3], [3, 4.5]], float)
# match 0: cur in its mask, ref in its mask                      → kept
# match 1: cur (1, 8) col 1 ✓; ref (8, 1) row 1 ✓ (the ref mask would reject the *cur* point,
#          row 8)                                                 → kept
# match 2: cur (2, 2) ✓; ref (2, 8) row 8 ✗ (the cur point is inside the ref mask)  → dropped
# match 3: cur x = 4.49 → col 4 ✓; ref y = 4.49 → row 4 ✓          → kept
# match 4: cur x = 4.5 → col 5 ✗                                  → dropped
# match 5: ref y = 4.5 → row 5 ✗                                  → dropped


def _masks():
    cur_mask = np.zeros((10, 10), np.uint8)
    cur_mask[:, :5] = 255
    ref_mask = np.zeros((10, 10), np.uint8)
    ref_mask[:5, :] = 255
    return cur_mask, ref_mask


def _frames(cur_mask, ref_mask):
    des = np.eye(6, dtype=np.float32)   # match i ↔ i, ratio 0 < 0.8
    return (FrameFeatures(1, CUR.copy(), des.copy(), cur_mask),
            FrameFeatures(0, REF.copy(), des.copy(), ref_mask))


def _run(cur, ref, cache=None):
    return correspondences(cur, ref, cv2.BFMatcher(cv2.NORM_L2), VOConfig(), cache)


def test_each_frame_mask_is_tested_on_its_own_points():
    cur_mask, ref_mask = _masks()
    p_ref, p_cur, ms = _run(*_frames(cur_mask, ref_mask))
    assert p_ref.tolist() == [[1, 1], [8, 1], [3, 4.49]]
    assert p_cur.tolist() == [[1, 1], [1, 8], [4.49, 3]]
    assert ms == 0.0


def test_one_mask_only():
    """Only the reference mask (rows 0..4): the reference points of matches 2 (row 8) and
    5 (row 5) fail → 0, 1, 3, 4 kept. Only the current mask (cols 0..4): match 4 (col 5) fails,
    and match 1's current point (1, 8) is inside it → 0, 1, 2, 3, 5 kept."""
    cur_mask, ref_mask = _masks()
    p_ref, p_cur, _ = _run(*_frames(None, ref_mask))
    assert p_cur.tolist() == CUR[[0, 1, 3, 4]].tolist() and p_ref.tolist() == REF[[0, 1, 3, 4]].tolist()
    p_ref, p_cur, _ = _run(*_frames(cur_mask, None))
    assert p_cur.tolist() == CUR[[0, 1, 2, 3, 5]].tolist() and p_ref.tolist() == REF[[0, 1, 2, 3, 5]].tolist()
    p_ref, p_cur, _ = _run(*_frames(None, None))
    assert p_cur.tolist() == CUR.tolist() and p_ref.tolist() == REF.tolist()


def test_cached_pairs_are_filtered_and_charged_the_recorded_time():
    """A cached (reference, current) pair replays its matches and its recorded cost; the masks
    still apply. The cache holds (query = current, train = reference) indices."""
    cur_mask, ref_mask = _masks()
    cur, ref = _frames(cur_mask, ref_mask)
    cache = {(0, 1): (np.array([3, 2, 0]), np.array([3, 2, 0]), 12.5)}
    p_ref, p_cur, ms = _run(cur, ref, cache)
    assert ms == 12.5
    assert p_cur.tolist() == [[4.49, 3], [1, 1]] and p_ref.tolist() == [[3, 4.49], [1, 1]]
    # a miss records the pair (indices in match order) and charges nothing now
    cache = {}
    _run(cur, ref, cache)
    qi, ti, _ = cache[(0, 1)]
    assert qi.tolist() == ti.tolist() == [0, 1, 2, 3, 4, 5]


def test_no_descriptors_or_too_few_reference_rows():
    cur_mask, ref_mask = _masks()
    cur, ref = _frames(cur_mask, ref_mask)
    ref.descriptors = ref.descriptors[:1]
    p_ref, p_cur, _ = _run(cur, ref)
    assert p_ref.shape == p_cur.shape == (0, 2)
