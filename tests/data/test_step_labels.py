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


def test_label_steps_dtypes_shapes_and_the_threshold_boundary(monkeypatch):
    """Every FrameLabels field has its documented dtype; a Sampson distance exactly at the
    threshold is not correct (< threshold_px); frames before i leave the cache, i stays."""
    import pixer_cv.eval.match_quality as mq

    rng = np.random.default_rng(1)
    X = np.c_[rng.uniform(-1.5, 1.5, 12), rng.uniform(-1, 1, 12), rng.uniform(4, 8, 12)]
    seq = _TwoViewSequence(X)
    det = _KnownPoints(seq)
    (frame,) = label_steps(seq, det, 1)
    assert (frame.points.dtype, frame.responses.dtype, frame.sizes.dtype, frame.octaves.dtype,
            frame.labels.dtype, frame.partners.dtype) == (np.float32, np.float32, np.float32, np.int32,
                                                         np.int8, np.int32)
    assert frame.shape == (1, 1) and frame.labels.shape == (12, 1) and frame.partners.tolist() == [1]
    assert frame.extra["parallax"].dtype == np.float32 and frame.extra["parallax"].shape == (12,)
    monkeypatch.setattr(mq, "sampson_px", lambda F, a, b: np.full(len(a), 1.0))  # exactly 1 px
    (at,) = label_steps(seq, det, 1, threshold_px=1.0)
    assert at.labels[:, 0].tolist() == [0] * 12 and np.all(at.extra["parallax"] == 0)
    (above,) = label_steps(seq, det, 1, threshold_px=1.0 + 1e-9)
    assert above.labels[:, 0].tolist() == [1] * 12


def test_label_steps_ratio_and_a_frame_without_keypoints():
    """The ratio is passed to the matcher (0 rejects every match); a frame with no keypoints
    gives an empty label set of the right shapes."""
    rng = np.random.default_rng(2)
    seq = _TwoViewSequence(np.c_[rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(4, 8, 6)])
    (none,) = label_steps(seq, _KnownPoints(seq), 1, ratio=0.0)
    assert none.labels[:, 0].tolist() == [0] * 6

    for nothing in ((), None):  # cv2 returns (), a Python detector may return None
        class Empty(_KnownPoints):
            def detectAndCompute(self, image, mask):
                return nothing, None

        (empty,) = label_steps(seq, Empty(seq), 1)
        assert empty.points.shape == (0, 2) and empty.labels.shape == (0, 1) and empty.labels.dtype == np.int8


def test_the_frame_shape_is_height_and_width_of_a_colour_image():
    rng = np.random.default_rng(2)

    class Colour(_TwoViewSequence):
        def image(self, k):
            return np.full((1, 1, 3), k, np.uint8)

    seq = Colour(np.c_[rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(4, 8, 6)])

    class Reads(_KnownPoints):
        def detectAndCompute(self, image, mask):
            return super().detectAndCompute(image[..., 0], mask)

    (f,) = label_steps(seq, Reads(seq), 1)
    assert f.shape == (1, 1)


def test_parallax_target_reference_below_one_pixel():
    """A median parallax of 0.5 px still normalises (0.25 → ½, 0.5 → 1)."""
    assert parallax_target([1, 1, 1], [0.25, 0.5, 2.0]).tolist() == [0.5, 1.0, 1.0]
    assert parallax_target(np.array([[1], [1]]), np.array([[1.0], [3.0]])).tolist() == [0.5, 1.0]


def test_translational_parallax_of_points_given_as_a_column():
    """(N, 1, 2) points (OpenCV's shape) read as (N, 2); the homogeneous divide is by w alone."""
    K = np.diag([100.0, 100.0, 1.0])
    R = np.array([[1.0, 0, 0], [0, 1, 0], [0.001, 0, 1]])  # w = 1 + 0.001·x/100 ≠ 1
    x_i = np.array([[[50.0, 20.0]], [[-30.0, 40.0]]])
    w = 1 + 0.001 * x_i[:, 0, 0] / 100
    expect = np.linalg.norm(x_i[:, 0, :] / w[:, None] - [[1.0, 2.0], [3.0, 4.0]], axis=1)
    got = translational_parallax(x_i, np.array([[[1.0, 2.0]], [[3.0, 4.0]]]), K, R)
    np.testing.assert_allclose(got, expect, rtol=1e-12)


def test_frames_with_targets_keeps_every_field(labelled):
    f = labelled[0]
    g = frames_with_targets([f])[0]
    for name in ("frame", "points", "responses", "sizes", "octaves", "labels", "partners", "shape"):
        a, b = getattr(f, name), getattr(g, name)
        assert (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b), name
    assert g.extra["target"].dtype == np.float32 and np.array_equal(g.extra["parallax"], f.extra["parallax"])
    bare = type(f)(f.frame, f.points, f.responses, f.sizes, f.octaves, f.labels, f.partners, f.shape, {})
    t = frames_with_targets([bare])[0].extra["target"]  # no parallax recorded: 0 parallax → the labels
    assert np.array_equal(t, np.where(f.labels[:, 0] == 1, 1.0, 0.0).astype(np.float32))


def test_step_labels_cached_names_its_file_and_reads_it_back(tmp_path, monkeypatch):
    import shutil

    from pixer_cv.data import step_labels as sl
    from pixer_cv.data.sequences import sample_path

    src = tmp_path / "tiny_seq"
    (src / "images").mkdir(parents=True)
    for name in sorted(p.name for p in (sample_path() / "images").iterdir())[:3]:
        shutil.copy(sample_path() / "images" / name, src / "images" / name)
    shutil.copy(sample_path() / "calib.txt", src / "calib.txt")
    (src / "poses.txt").write_text("".join((sample_path() / "poses.txt").read_text().splitlines(True)[:3]))
    frames = sl.step_labels_cached(src, "orb", tmp_path / "cache", 1)
    path = tmp_path / "cache" / "tiny_seq__ORB__step1_stride1_pool1.5.npz"
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == [path.name]
    back, meta = load_labels(path)
    assert meta == {"sequence": "tiny_seq", "detector": "ORB", "step": 1, "stride": 1, "pool": 1.5}
    assert [f.frame for f in frames] == [0, 1] and len(frames[0].points) > 2000  # ORB-2000 over-detected
    monkeypatch.setattr(sl, "label_steps", lambda *a, **k: pytest.fail("the cache was not read"))
    again = sl.step_labels_cached(src, "ORB", tmp_path / "cache", 1)
    assert np.array_equal(again[1].labels, frames[1].labels)
    monkeypatch.undo()
    plain = sl.step_labels_cached(src, "ORB", tmp_path / "cache", 1, pool=1.0, stride=2)
    assert (tmp_path / "cache" / "tiny_seq__ORB__step1_stride2_pool1.npz").is_file()
    assert [f.frame for f in plain] == [0] and len(plain[0].points) <= 2000


def test_the_defaults_are_lowes_ratio_and_one_pixel(labelled):
    from pixer_cv.cli.pose_quality import cut
    from pixer_cv.data.sequences import load_sequence

    explicit = label_steps(cut(load_sequence("sample"), (0, 3)), cv2.ORB_create(500), 1, ratio=0.8, threshold_px=1.0)
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(explicit, labelled))
    loose = label_steps(cut(load_sequence("sample"), (0, 3)), cv2.ORB_create(500), 1, ratio=1.8, threshold_px=2.0)
    assert sum(int(f.labels.sum()) for f in loose) > sum(int(f.labels.sum()) for f in labelled)


def test_targets_read_the_recorded_parallax():
    """Three correct matches of parallax 2, 4, 6: targets ½, 1, 1 — not 1, 1, 1 as without it."""
    from pixer_cv.data.utility_labels import FrameLabels

    f = FrameLabels(frame=0, points=np.zeros((3, 2), np.float32), responses=np.zeros(3, np.float32),
                    sizes=np.ones(3, np.float32), octaves=np.zeros(3, np.int32),
                    labels=np.ones((3, 1), np.int8), partners=np.array([1], np.int32), shape=(10, 10),
                    extra={"parallax": np.array([2.0, 4.0, 6.0], np.float32)})
    assert frames_with_targets([f])[0].extra["target"].tolist() == [0.5, 1.0, 1.0]
