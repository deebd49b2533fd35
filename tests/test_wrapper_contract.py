"""Tests written against planted bugs (each fails on the bug named in its docstring).

Reference rules are computed here, not with the library's helpers: pixel (row, col) of a
keypoint (x, y) is (floor(y + 0.5), floor(x + 0.5)).
"""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.policies import Fixed, Spread, spread_select


def _pixels(kps, shape):
    rows = [min(max(math.floor(k.pt[1] + 0.5), 0), shape[0] - 1) for k in kps]
    cols = [min(max(math.floor(k.pt[0] + 0.5), 0), shape[1] - 1) for k in kps]
    return np.asarray(rows, int), np.asarray(cols, int)


# --------------------------------------------------------------------------- mask vs filter
@pytest.mark.parametrize("make", [lambda: cv2.ORB_create(500),
                                  lambda: cv2.GFTTDetector_create(maxCorners=500)])
def test_mask_mode_refills_a_capped_detector_inside_f(make, kitti_frame, ramp_pixer):
    """Bug: mask mode passes only the user mask to the detector (behaves like filter).
    (OpenCV's SIFT applies its ``nfeatures`` cap before the mask, so it does not refill.)"""
    policy = Fixed(p_t=0.5, sigma_t=1.0)          # ramp model: F = right half (x ≥ W/2)
    masked = pixer_cv.wrap(make(), model=ramp_pixer, mode="mask", policy=policy).detect(kitti_frame)
    filtered = pixer_cv.wrap(make(), model=ramp_pixer, mode="filter", policy=policy).detect(kitti_frame)
    w = kitti_frame.shape[1]
    assert len(masked) == 500                     # the cap, refilled inside F
    assert len(filtered) < 0.8 * 500              # the bare detector's keypoints inside F only
    for kps in (masked, filtered):
        _, cols = _pixels(kps, kitti_frame.shape)
        assert (cols / (w - 1) >= 0.5).all()


def test_mask_mode_refills_a_learned_adapter(kitti_frame, ramp_pixer, random_pixer):
    """Same planted bug, for a dense learned adapter (SiLK head of the random network)."""
    from pixer_cv.adapters.silk import SilkDetector

    policy = Fixed(p_t=0.5, sigma_t=1.0)
    make = lambda: SilkDetector(random_pixer, max_keypoints=300)  # noqa: E731
    masked = pixer_cv.wrap(make(), model=ramp_pixer, mode="mask", policy=policy).detect(kitti_frame)
    filtered = pixer_cv.wrap(make(), model=ramp_pixer, mode="filter", policy=policy).detect(kitti_frame)
    assert len(masked) == 300 and len(filtered) < 0.8 * 300


# --------------------------------------------------------------------------- no escape
@pytest.mark.parametrize("mode", ["filter", "mask"])
@pytest.mark.parametrize("name", ["ORB", "SIFT", "FAST_RAW", "GFTT_RAW"])
def test_explicit_examples_never_escape_f(mode, name, camera, kitti_frame, ramp_pixer):
    """Bug: filter mode ignores F (the fuzz caught it only in some runs): fixed valid inputs,
    both modes, a user mask; every keypoint inside F ∧ user mask by the rule computed here."""
    for image in (camera, kitti_frame, cv2.resize(kitti_frame, (320, 97))):
        h, w = image.shape
        user = np.zeros((h, w), np.uint8)
        user[: h * 3 // 4, w // 5:] = 255
        for p_t, sigma_t in ((0.3, 0.8), (0.6, 0.5)):
            det = pixer_cv.wrap(pixer_cv.create(name), model=ramp_pixer, mode=mode, p_t=p_t,
                                sigma_t=sigma_t)
            kps = det.detect(image, user)
            rows, cols = _pixels(kps, image.shape)
            P, U = cols / (w - 1), rows / (h - 1)   # the ramp model's maps
            assert len(kps) > 0
            assert ((P >= p_t - 1e-6) & (U <= sigma_t + 1e-6)).all()
            assert (user[rows, cols] > 0).all()


# --------------------------------------------------------------------------- spread_select
def test_spread_select_exact_picks():
    """Bugs: cells keyed by x only; round order by cell id instead of score; inverted tie-break."""
    # four cells of 10 px: A=(0,0) B=(1,0) C=(0,1) D=(1,1) (cell x, cell y)
    pts = np.array([[1, 1], [2, 2], [3, 3],        # A: scores 0.9, 0.8, 0.1
                    [12, 1], [13, 2],              # B: 0.5, 0.4
                    [1, 12],                       # C: 0.95 (same x-cell as A)
                    [12, 12], [13, 13]], float)    # D: 0.2, 0.2 (tie: responses 1, 5)
    score = np.array([0.9, 0.8, 0.1, 0.5, 0.4, 0.95, 0.2, 0.2])
    tie = np.array([0, 0, 0, 0, 0, 0, 1.0, 5.0])
    # round 0 takes each cell's best: C(0.95) A(0.9) B(0.5) D(the tie → response 5: index 7)
    assert spread_select(pts, score, 4, cell=10, tiebreak=tie).tolist() == [0, 3, 5, 7]
    # budget 3: round 0 in score order C, A, B → D's best is left out
    assert spread_select(pts, score, 3, cell=10, tiebreak=tie).tolist() == [0, 3, 5]
    # budget 6: all round-0 picks, then round 1 in score order: A's 0.8, B's 0.4
    assert spread_select(pts, score, 6, cell=10, tiebreak=tie).tolist() == [0, 1, 3, 4, 5, 7]
    # budget 1 is the global best, 2 adds A's best (not A's second)
    assert spread_select(pts, score, 2, cell=10, tiebreak=tie).tolist() == [0, 5]


def test_spread_veto_exact():
    pts = np.array([[1, 1], [2, 2], [3, 3], [40, 40], [70, 5], [71, 6]], float)
    s = np.array([0.9, 0.1, 0.5, 0.2, 0.3, 0.8])
    zeros = np.zeros(6)
    # keep round(0.7·6) = 4; veto ⌈0.3·6⌉ = 2: the two lowest S (indices 1, 3)
    assert Spread(keep=0.7, pool=1, veto=0.3).select(pts, s, zeros, zeros, (100, 100)).tolist() == [0, 2, 4, 5]
    # the veto never leaves fewer than the target: keep round(5.4) = 5 → only 1 vetoed (index 1)
    assert Spread(keep=0.9, pool=1, veto=0.3).select(pts, s, zeros, zeros, (100, 100)).tolist() == [0, 2, 3, 4, 5]
    # the target is of the bare count: 6 candidates, the bare detector returned 3 → keep 3, the
    # best S of each 32-px cell: (0,0) → 0 (0.9), (1,1) → 3 (0.2), (2,0) → 5 (0.8)
    assert Spread(keep=1.0, pool=2).select(pts, s, zeros, zeros, (100, 100), n_bare=3).tolist() == [0, 3, 5]
    # ... and with a floor of 5 of a halving target (round(0.5·6) = 3 < 5)
    assert len(Spread(keep=0.5, pool=1, floor=5).select(pts, s, zeros, zeros, (100, 100))) == 5
    assert Spread(keep=1.0, pool=1, veto=0.5).select(pts, s, zeros, zeros, (100, 100)) is None
    with pytest.raises(ValueError):
        Spread(veto=1.0)


def test_default_keeps_the_detector_order(kitti_frame, ramp_pixer):
    """wrap()'s default returns a subsequence of the over-detecting detector's output (what the
    detector returns at its raised cap), in its order."""
    bare = cv2.ORB_create(3000).detect(kitti_frame)  # the default's pool = 1.5 × 2000
    kept = pixer_cv.wrap(cv2.ORB_create(2000), model=ramp_pixer).detect(kitti_frame)
    key = lambda k: (k.pt, k.octave, k.size, k.angle, k.response)  # noqa: E731
    pos = {key(k): i for i, k in enumerate(bare)}
    assert len(pos) == len(bare)
    idx = [pos[key(k)] for k in kept]
    assert idx == sorted(idx) and len(set(idx)) == len(idx)


def test_pixel_rule_values():
    """Planted bug: another pixel rule (floor(x), round-half-even). Expected values by hand."""
    from pixer_cv.runtime.preprocess import pixel_index

    pts = np.array([[2.4, 0.0], [2.5, 1.5], [2.6, 2.49], [-0.7, 9.9], [99.5, -0.5], [3.5, 4.5]])
    rows, cols = pixel_index(pts, (10, 100))
    assert cols.tolist() == [2, 3, 3, 0, 99, 4]
    assert rows.tolist() == [0, 2, 2, 9, 0, 5]


def test_filter_keeps_exactly_the_keypoints_inside_f_by_the_rule(kitti_frame, ramp_pixer):
    """Kept = the bare keypoints whose pixel (by the rule computed here) is in F, both ways."""
    bare = cv2.ORB_create(3000).detect(kitti_frame)
    w = kitti_frame.shape[1]
    for p_t in (0.2, 0.35, 0.5, 0.65, 0.8):
        kept = pixer_cv.wrap(cv2.ORB_create(3000), model=ramp_pixer,
                             policy=Fixed(p_t=p_t, sigma_t=1.0)).detect(kitti_frame)
        _, cols = _pixels(bare, kitti_frame.shape)
        expect = {(k.pt, k.octave) for k, c in zip(bare, cols) if np.float32(c) / np.float32(w - 1) >= p_t}
        assert {(k.pt, k.octave) for k in kept} == expect


def test_spread_by_response_ranks_outside_the_veto():
    from pixer_cv.policies import parse_policy

    pts = np.array([[1, 1], [2, 2], [3, 3], [12, 1], [13, 2], [1, 12]], float)
    s = np.array([0.1, 0.9, 0.8, 0.7, 0.6, 0.5])            # index 0 is vetoed (lowest S)
    resp = np.array([9.0, 1.0, 2.0, 3.0, 4.0, 5.0])         # ... although its response is the best
    zeros = np.zeros(6)
    # keep 3 of 6 (veto ⌈0.2·6⌉ = 2 lowest S: indices 0, 5): cells A={1,2}, B={3,4}, round 0
    # by response: B's 4 (4.0), A's 2 (2.0); round 1: B's 3 (3.0)
    pol = Spread(keep=0.5, pool=1, rank="response", veto=0.2, cell=10)
    assert pol.select(pts, s, zeros, resp, (20, 20)).tolist() == [2, 3, 4]
    assert parse_policy("spread:keep=0.5,pool=1,rank=response,veto=0.2,cell=10") == pol
    # without a veto, rank=response needs no maps (it is the no-learning spread control)
    assert not Spread(rank="response").needs_maps() and Spread(rank="response", veto=0.1).needs_maps()
