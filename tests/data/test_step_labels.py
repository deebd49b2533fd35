"""Step labels weighted by translational parallax (issue #34 item 3): exact values by hand,
then real frames, the cache round trip and the training target."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from pixer_cv.data.step_labels import (frames_with_targets, label_steps, parallax_target,
                                       translational_parallax)
from pixer_cv.data.utility_labels import load_labels, save_labels


def test_parallax_by_hand():
    """f = 100, principal point 0: the infinite homography of Rz(90°) is the rotation itself,
    (10, 0) → (0, 10); the match sits at (3, 14): parallax |(3, 4)| = 5. No rotation: the flow."""
    K = np.diag([100.0, 100.0, 1.0])
    a = math.radians(90)
    Rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    assert translational_parallax([[10.0, 0.0]], [[3.0, 14.0]], K, Rz)[0] == pytest.approx(5.0, abs=1e-12)
    assert translational_parallax([[1.0, 2.0], [0, 0]], [[4.0, 6.0], [0, 0]], K, np.eye(3)).tolist() == [5.0, 0.0]


def test_parallax_target_by_hand():
    """correct parallaxes 2, 4, 6 → median 4 → ½, 1, 1; wrong 0; no partner −1."""
    t = parallax_target([1, 1, 1, 0, -1], [2, 4, 6, 9, 9])
    assert t.tolist() == [0.5, 1.0, 1.0, 0.0, -1.0] and t.dtype == np.float32
    assert parallax_target([0, -1], [1, 1]).tolist() == [0.0, -1.0]  # nothing correct
    assert parallax_target([1, 1], [0, 0]).tolist() == [1.0, 1.0]  # no parallax at all


@pytest.fixture(scope="module")
def labelled():
    from pixer_cv.cli.pose_quality import cut
    from pixer_cv.data.sequences import load_sequence

    return label_steps(cut(load_sequence("sample"), (0, 3)), cv2.ORB_create(500), 1)


def test_label_steps_on_real_frames(labelled, tmp_path):
    assert [f.frame for f in labelled] == [0, 1] and [f.partners.tolist() for f in labelled] == [[1], [2]]
    for f in labelled:
        lab, par = f.labels[:, 0], f.extra["parallax"]
        assert set(np.unique(lab)) <= {0, 1} and 0.2 < lab.mean() < 0.9
        assert np.all(par[lab == 0] == 0) and np.all(par[lab == 1] > 0)
    save_labels(labelled, tmp_path / "l.npz", {"x": 1})
    back, meta = load_labels(tmp_path / "l.npz")
    assert meta == {"x": 1}
    assert np.array_equal(back[1].extra["parallax"], labelled[1].extra["parallax"])
    t = frames_with_targets(back)[0].extra["target"]
    assert np.all((t >= 0) & (t <= 1)) and np.array_equal(t > 0, back[0].labels[:, 0] == 1)


def test_the_partner_is_step_frames_later():
    from pixer_cv.cli.pose_quality import cut
    from pixer_cv.data.sequences import load_sequence

    frames = label_steps(cut(load_sequence("sample"), (0, 4)), cv2.ORB_create(200), 2)
    assert [(f.frame, f.partners.tolist()) for f in frames] == [(0, [2]), (1, [3])]
    assert label_steps(cut(load_sequence("sample"), (0, 4)), cv2.ORB_create(200), 1, stride=2)[1].frame == 2


def test_evaluation_sequences_are_refused():
    class Seq:
        name = "kitti_00_first200"

    with pytest.raises(ValueError, match="evaluation sequence"):
        label_steps(Seq(), cv2.ORB_create(10), 1)
    with pytest.raises(ValueError, match="step and stride"):
        label_steps(type("S", (), {"name": "x"})(), cv2.ORB_create(10), 0)


def test_prepare_frames_uses_the_weighted_target(labelled, random_pixer):
    from pixer_cv.cli.pose_quality import cut
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.training.utility import prepare_frames

    seq = cut(load_sequence("sample"), (0, 3))
    frames = prepare_frames(random_pixer.net.eval(), seq, frames_with_targets(labelled[:1]), "s")
    expect = frames_with_targets(labelled[:1])[0].extra["target"]
    assert np.array_equal(frames[0].target.numpy(), expect)


class _TwoViewSequence:
    """Two posed frames of synthetic 3D points (camera-to-world poses; frame 1 = yaw 12°, 0.5 m
    forward and 0.2 m sideways); image k is a 1×1 array holding k."""

    name = "synthetic_two_view"

    def __init__(self, X):
        self.K = np.array([[400.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
        a = math.radians(12)
        T1 = np.eye(4)
        T1[:3, :3] = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
        T1[:3, 3] = [0.2, 0.0, 0.5]
        self.poses = np.stack([np.eye(4), T1])
        self.X = X

    def __len__(self):
        return 2

    def image(self, k):
        return np.full((1, 1), k, np.uint8)

    def project(self, k, X):
        Xc = (X - self.poses[k][:3, 3]) @ self.poses[k][:3, :3]  # world → camera k
        return Xc[:, :2] / Xc[:, 2:] * [400.0, 400.0] + [320, 240]


class _KnownPoints:
    """A detector returning the projections of the sequence's points, each with its own
    32-byte descriptor (exact matches)."""

    def __init__(self, seq):
        self.seq = seq
        self.des = np.random.default_rng(0).integers(0, 256, (len(seq.X), 32), dtype=np.uint8)

    def defaultNorm(self):
        return cv2.NORM_HAMMING

    def detectAndCompute(self, image, mask):
        pts = self.seq.project(int(image[0, 0]), self.seq.X)
        return [cv2.KeyPoint(float(x), float(y), 7.0, -1, 1.0) for x, y in pts], self.des


def test_parallax_of_label_steps_is_the_translation_flow():
    """Each correct match's parallax is the displacement the translation alone causes: the
    point projected in camera 1 with the true pose minus with the rotation only — ~0 for points
    1e6 m away, several px near. An inverted relative rotation gives ~2× the 12° flow instead."""
    rng = np.random.default_rng(1)
    near = np.c_[rng.uniform(-1.5, 1.5, 12), rng.uniform(-1, 1, 12), rng.uniform(4, 8, 12)]
    far = near * 1e6
    seq = _TwoViewSequence(np.r_[near, far])
    (frame,) = label_steps(seq, _KnownPoints(seq), 1)
    assert frame.labels[:, 0].tolist() == [1] * 24
    R1, t1 = seq.poses[1][:3, :3], seq.poses[1][:3, 3]
    Xc = seq.X @ R1  # the rotation only: camera 1 at the origin with R1
    rot_only = Xc[:, :2] / Xc[:, 2:] * 400.0 + [320, 240]
    expected = np.linalg.norm(seq.project(1, seq.X) - rot_only, axis=1)
    np.testing.assert_allclose(frame.extra["parallax"], expected, atol=1e-3)
    assert expected[:12].min() > 3.0 and expected[12:].max() < 1e-4


def test_targets_average_only_the_columns_with_a_verdict():
    """Two label columns: the first says correct (target 1, the frame's only correct), the
    second has no partner (−1): the mean is over the one verdict → 1.0, not ½. Both −1 → −1."""
    from pixer_cv.data.utility_labels import FrameLabels

    f = FrameLabels(frame=0, points=np.zeros((3, 2), np.float32), responses=np.zeros(3, np.float32),
                    sizes=np.ones(3, np.float32), octaves=np.zeros(3, np.int32),
                    labels=np.array([[1, -1], [0, 1], [-1, -1]], np.int8), partners=np.array([1, 2], np.int32),
                    shape=(10, 10), extra={"parallax": np.array([[2.0, 0.0], [0.0, 3.0], [0.0, 0.0]], np.float32)})
    t = frames_with_targets([f])[0].extra["target"]
    assert t.tolist() == [1.0, 0.5, -1.0]
