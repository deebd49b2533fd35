"""Exact track checks of the KLT front-end (issue #23): status, finiteness, the image bounds
(0 ≤ x ≤ W − 1, 0 ≤ y ≤ H − 1, borders included) and the forward–backward threshold
(error ≤ fb_max_px kept). Lucas–Kanade itself is replaced by a stub returning known
positions, so the checks are tested on exact numbers (offsets are binary-exact: the error
of (0.75, 1.0) is exactly 1.25)."""
from __future__ import annotations

import numpy as np
import pytest

from pixer_cv.eval import klt
from pixer_cv.eval.klt import KLTOptions, track

H, W = 10, 20
REF_IMG = np.zeros((H, W), np.uint8)
CUR_IMG = np.zeros((H, W), np.uint8)
NAN = float("nan")

#            start      forward        status  backward offset  back status
TRACKS = [((5, 5), (6, 5), 1, (0.75, 1.0), 1),    # 0: inside; fb error 1.25
          ((3, 3), (19, 9), 1, (1.0, 0.0), 1),    # 1: exactly on the far corner (x = W−1, y = H−1)
          ((3, 4), (19.25, 5), 1, (0.0, 0.0), 1),  # 2: x > W − 1
          ((3, 5), (-0.25, 5), 1, (0.0, 0.0), 1),  # 3: x < 0
          ((2, 2), (0, 0), 1, (0.0, 1.5), 1),     # 4: exactly on the near corner; fb error 1.5
          ((4, 4), (5, 5), 0, (0.0, 0.0), 1),     # 5: LK status 0
          ((4, 5), (NAN, 3), 1, (0.0, 0.0), 1),   # 6: not finite
          ((5, 6), (5, 9.25), 1, (0.0, 0.0), 1),  # 7: y > H − 1
          ((6, 6), (7, 7), 1, (0.0, 0.0), 0),     # 8: backward status 0
          ((7, 7), (8, 8), 1, (1.25, 0.0), 1),    # 9: fb error exactly 1.25
          ((8, 8), (9, 8.75), 1, (0.0, 1.0), 1)]  # 10: fb error 1.0

PTS = np.array([t[0] for t in TRACKS], np.float32)
FWD = np.array([t[1] for t in TRACKS], np.float32)
BACK = PTS + np.array([t[3] for t in TRACKS], np.float32)


@pytest.fixture
def lk_stub(monkeypatch):
    calls = []

    def fake(prev, nxt, pts, next_pts, **kwargs):
        forward = prev is REF_IMG
        calls.append("forward" if forward else "backward")
        assert nxt is (CUR_IMG if forward else REF_IMG)
        assert kwargs["winSize"] == (21, 21) and kwargs["maxLevel"] == 3
        out = FWD if forward else BACK
        status = np.array([t[2] if forward else t[4] for t in TRACKS], np.uint8)
        return out.reshape(-1, 1, 2).copy(), status.reshape(-1, 1), np.zeros((len(TRACKS), 1), np.float32)

    monkeypatch.setattr(klt.cv2, "calcOpticalFlowPyrLK", fake)
    return calls


def test_bounds_status_and_finiteness(lk_stub):
    """Without the forward–backward check: 0, 1 (far corner), 4 (near corner), 8, 9, 10."""
    p_ref, p_cur = track(REF_IMG, CUR_IMG, PTS)
    assert lk_stub == ["forward"]
    assert p_ref.tolist() == PTS[[0, 1, 4, 8, 9, 10]].tolist()
    assert p_cur.tolist() == FWD[[0, 1, 4, 8, 9, 10]].tolist()
    assert p_ref.dtype == np.float32 and p_cur.dtype == np.float32


def test_forward_backward_threshold_is_inclusive(lk_stub):
    """fb_max_px 1.25: 0 (1.25) and 9 (1.25) stay, 1 (1.0) and 10 (1.0) stay, 4 (1.5) and
    8 (backward status 0) go. fb_max_px 1.0: only 1 and 10."""
    p_ref, p_cur = track(REF_IMG, CUR_IMG, PTS, KLTOptions(fb_check=True, fb_max_px=1.25))
    assert lk_stub == ["forward", "backward"]
    assert p_ref.tolist() == PTS[[0, 1, 9, 10]].tolist() and p_cur.tolist() == FWD[[0, 1, 9, 10]].tolist()
    p_ref, _ = track(REF_IMG, CUR_IMG, PTS, KLTOptions(fb_check=True, fb_max_px=1.0))
    assert p_ref.tolist() == PTS[[1, 10]].tolist()
    # just below 1.0: nothing is within
    p_ref, _ = track(REF_IMG, CUR_IMG, PTS, KLTOptions(fb_check=True, fb_max_px=0.999))
    assert p_ref.tolist() == []


def test_no_points(lk_stub):
    p_ref, p_cur = track(REF_IMG, CUR_IMG, np.zeros((0, 2), np.float32))
    assert p_ref.shape == p_cur.shape == (0, 2) and lk_stub == []
