"""Utility labels from ground-truth geometry: closed-form cases on real pixels."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences.base import Sequence
from pixer_cv.data.utility_labels import (LabelConfig, label_sequence, labels_cached, load_labels,
                                          save_labels)
from pixer_cv.eval.matching import ratio_test_match

K = np.array([[718.856, 0, 607.19], [0, 718.856, 185.22], [0, 0, 1.0]])


def _sequence(tmp_path, frames, step_m=0.4, name="synthetic"):
    """Frames written as PNGs, cameras translated along +x by ``step_m`` per frame (R = I)."""
    paths, poses = [], []
    for i, img in enumerate(frames):
        path = tmp_path / f"{i:06d}.png"
        cv2.imwrite(str(path), img)
        paths.append(path)
        T = np.eye(4)
        T[0, 3] = step_m * i
        poses.append(T)
    return Sequence(name, paths, K, np.stack(poses), np.arange(len(frames), dtype=float))


@pytest.fixture()
def orb():
    return cv2.ORB_create(500)


def test_identical_frames_every_ratio_test_match_is_correct(tmp_path, kitti_frame, orb):
    """Same pixels, pure x translation: every match has Δy = 0, so Sampson = 0 < 1 px — the
    positives are exactly the ratio-test matches."""
    seq = _sequence(tmp_path, [kitti_frame] * 3, step_m=1.0)
    frames = label_sequence(seq, orb, LabelConfig(min_baselines=(0.5,)))
    assert [f.frame for f in frames] == [0, 1] and frames[0].partners.tolist() == [1]
    _, des = orb.detectAndCompute(kitti_frame, None)
    q, _ = ratio_test_match(cv2.BFMatcher(cv2.NORM_HAMMING), des, des, 0.8)
    col = frames[0].labels[:, 0]
    assert set(np.unique(col)) <= {0, 1}
    assert int((col == 1).sum()) == len(q) > 300


def test_vertical_shift_makes_every_match_wrong(tmp_path, kitti_frame, orb):
    """Frame 1 is frame 0 moved 5 px down while the poses say pure x translation: epipolar lines
    are horizontal, every match is off by Δy = 5 px, Sampson = 5/√2 ≈ 3.54 px > 1 → label 0."""
    shifted = np.zeros_like(kitti_frame)
    shifted[5:] = kitti_frame[:-5]
    seq = _sequence(tmp_path, [kitti_frame, shifted], step_m=1.0)
    frames = label_sequence(seq, orb, LabelConfig(min_baselines=(0.5,)))
    assert len(frames) == 1 and (frames[0].labels[:, 0] == 0).all()
    # with a 4-px threshold (> 3.54 px) the same matches count as correct
    loose = label_sequence(seq, orb, LabelConfig(min_baselines=(0.5,), threshold_px=4.0))
    assert (loose[0].labels[:, 0] == 1).sum() > 200


def test_partners_by_baseline_and_missing_ones(tmp_path, kitti_frame, orb):
    """Steps of 0.4 m: baseline 0.5 → the frame 2 ahead (0.8 m), 1.5 → 4 ahead (1.6 m); frames
    without such a partner get −1 in that column."""
    small = np.ascontiguousarray(kitti_frame[:, :400])
    seq = _sequence(tmp_path, [small] * 6, step_m=0.4)
    frames = label_sequence(seq, orb, LabelConfig(min_baselines=(0.5, 1.5)))
    assert [f.partners.tolist() for f in frames] == [[2, 4], [3, 5], [4, -1], [5, -1], [-1, -1]]
    assert (frames[2].labels[:, 1] == -1).all() and (frames[4].labels == -1).all()
    assert frames[0].labels.shape == (len(frames[0].points), 2) and frames[0].shape == small.shape


def test_evaluation_sequences_are_refused(tmp_path, kitti_frame, orb):
    seq = _sequence(tmp_path, [kitti_frame] * 2, name="kitti_00_first200")
    with pytest.raises(ValueError, match="evaluation sequence"):
        label_sequence(seq, orb)
    assert len(label_sequence(seq, orb, LabelConfig(min_baselines=(0.1,)), allow_evaluation=True)) == 1


def test_cache_round_trip_and_reuse(tmp_path, kitti_frame, orb):
    seq_dir = tmp_path / "seq"
    (seq_dir / "images").mkdir(parents=True)
    small = np.ascontiguousarray(kitti_frame[:200, :500])
    for i in range(3):
        cv2.imwrite(str(seq_dir / "images" / f"{i:06d}.png"), small)
    (seq_dir / "calib.txt").write_text("718.856 718.856 250 100\n")
    (seq_dir / "poses.txt").write_text("".join(f"1 0 0 {0.6 * i} 0 1 0 0 0 0 1 0\n" for i in range(3)))
    (seq_dir / "timestamps.txt").write_text("0\n0.1\n0.2\n")
    cfg = LabelConfig(min_baselines=(0.5,))
    first = labels_cached(seq_dir, "ORB", tmp_path / "cache", cfg, nfeatures=300)
    files = list((tmp_path / "cache").glob("*.npz"))
    assert len(files) == 1 and files[0].name.startswith("seq__ORB__")
    mtime = files[0].stat().st_mtime_ns
    again = labels_cached(seq_dir, "ORB", tmp_path / "cache", cfg, nfeatures=300)
    assert files[0].stat().st_mtime_ns == mtime  # read, not recomputed
    for a, b in zip(first, again):
        assert a.frame == b.frame and np.array_equal(a.labels, b.labels) and np.array_equal(a.points, b.points)
    save_labels(first, tmp_path / "x.npz", {"k": 1})
    loaded, meta = load_labels(tmp_path / "x.npz")
    assert meta == {"k": 1} and [f.partners.tolist() for f in loaded] == [f.partners.tolist() for f in first]


def test_label_config_validation():
    for bad in ({"min_baselines": ()}, {"min_baselines": (0.0,)}, {"ratio": 1.5}, {"threshold_px": 0},
                {"max_gap": 0}, {"stride": 0}):
        with pytest.raises(ValueError):
            LabelConfig(**bad)
    assert LabelConfig().key() == LabelConfig().key() != LabelConfig(ratio=0.7).key()
