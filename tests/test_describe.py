"""pixer_cv.describe: describing only the chosen candidates gives describe-all's rows (exact)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.describe import BORDER, border_rule_holds, defer


class ORB:
    """Looks like cv2's ORB to :data:`BORDER` (by type name): keeps keypoints with
    ``edge ≤ x < W − edge`` (and y), shifted by ``off`` (a wrong rule); a keypoint's descriptor
    is (x, y) as uint8. Records the x of the keypoints of every ``compute`` call."""

    def __init__(self, edge=3, off=0.0, drop_x=None):
        self.edge, self.off, self.drop_x, self.calls = edge, off, drop_x, []

    def getEdgeThreshold(self):
        return self.edge

    def compute(self, image, keypoints, descriptors=None):
        h, w = image.shape[:2]
        self.calls.append([kp.pt[0] for kp in keypoints])
        e = self.edge + self.off
        kept = [kp for kp in keypoints if e <= kp.pt[0] < w - e and e <= kp.pt[1] < h - e
                and kp.pt[0] != self.drop_x]
        des = np.array([[kp.pt[0], kp.pt[1]] for kp in kept], np.uint8).reshape(-1, 2)
        return tuple(kept), (des if kept else None)


IMG = np.zeros((20, 20), np.uint8)
# edge 3 on a 20-px image: kept iff 3 ≤ x < 17 — x = 2 and 17 dropped, 3 and 16 the boundaries
XS = [2.0, 3.0, 9.0, 12.0, 16.0, 17.0]
CANDS = tuple(cv2.KeyPoint(x, 10.0, 7.0) for x in XS)


def _defer(ext, cands=CANDS, checked=None):
    return defer(ext, lambda k: ext.compute(IMG, k), IMG.shape, cands, {} if checked is None else checked)


def test_border_is_the_edge_threshold():
    assert BORDER.get("ORB")(ORB(edge=31)) == 31


def test_deferred_keypoints_and_rows_equal_describe_all():
    ext = ORB()
    checked = {}
    later = _defer(ext, checked=checked)
    assert ext.calls == [[2.0, 3.0, 16.0, 17.0, 10.0, 10.0, 10.0, 10.0]]  # the probes only
    assert checked == {("ORB", 3, (20, 20)): True}
    assert [kp.pt[0] for kp in later.keypoints] == [3.0, 9.0, 12.0, 16.0]  # describe-all's
    _, every = ORB().compute(IMG, CANDS)
    for idx in ([0, 1, 2, 3], [1, 3], [0], [3]):
        got = later.rows(np.array(idx))
        assert got.dtype == np.uint8 and got.tolist() == every[idx].tolist()
    assert ext.calls[-1] == [16.0]  # rows([3]) describes that keypoint alone
    assert later.rows(np.array([], np.int64)) is None
    _defer(ext, checked=checked)
    assert len(ext.calls) == 5  # no new call: the rule is probed once per extractor and size


def test_probe_rejects_a_wrong_rule():
    assert not border_rule_holds(lambda k: ORB(off=0.5).compute(IMG, k), IMG.shape, 3)
    assert _defer(ORB(off=1.0)) is None
    assert not border_rule_holds(lambda k: ORB().compute(IMG, k), (8, 20), 3)  # 8 ≤ 2·3 + 2


def test_not_applied():
    class BRISK(ORB):
        pass

    assert _defer(BRISK()) is None  # no border rule known
    assert _defer(ORB(), CANDS[:2] + (cv2.KeyPoint(9.5, 10.0, 7.0),)) is None  # off the grid
    octave1 = CANDS[:2] + (cv2.KeyPoint(9.0, 10.0, 7.0, -1, 0, 1),)
    assert _defer(ORB(), octave1) is None  # compute reorders by octave
    assert _defer(ORB(), ()) is None


def test_a_dropped_keypoint_raises():
    later = _defer(ORB(drop_x=9.0))
    with pytest.raises(RuntimeError, match="BORDER is wrong"):
        later.rows(np.array([1, 2]))


def test_real_orb_bit_exact():
    """FAST keypoints on a textured image described by cv2's ORB: the survivors are
    describe-all's keypoints and any kept subset's rows are the describe-all rows."""
    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(rng.integers(0, 256, (120, 200), dtype=np.uint8), (3, 3), 0)
    cands = tuple(cv2.FastFeatureDetector_create(10).detect(img))
    orb = cv2.ORB_create()
    all_kps, all_des = orb.compute(img, cands)
    later = defer(orb, lambda k: orb.compute(img, k), img.shape, cands, {})
    assert len(cands) > len(all_kps) > 100  # the border drops some
    assert [k.pt for k in later.keypoints] == [k.pt for k in all_kps]
    idx = np.sort(rng.choice(len(all_kps), len(all_kps) // 2, replace=False))
    assert np.array_equal(later.rows(idx), all_des[idx])
