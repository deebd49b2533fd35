"""Exact timestamp association and frame sub-sequences (issue #23).

Stamps are multiples of 1/8 s, so every difference below is exact in binary and the
tolerance boundary (|dt| = max_dt is accepted) is tested exactly.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pixer_cv.data.sequences import Sequence, load_sequence
from pixer_cv.data.sequences.base import associate_nearest, timestamps_or_indices

REF = np.array([3.0, 1.0, 2.0, 5.0])  # unsorted: index 0 → 3.0, 1 → 1.0, 2 → 2.0, 3 → 5.0


def test_associate_nearest_lower_upper_and_tolerance():
    """max_dt = 0.375. Expected index per query (nearest stamp, then the tolerance):
    1.25  → 1.0 (0.25) beats 2.0 (0.75)                    → 1  (the upper is out of tolerance)
    1.375 → 1.0 at exactly 0.375 = max_dt (accepted)         → 1
    1.625 → 2.0 at exactly 0.375 beats 1.0 (0.625)           → 2
    2.75  → 3.0 (0.25) beats 2.0 (0.75)                      → 0
    0.75  → before every stamp: 1.0 (0.25)                   → 1
    5.25  → after every stamp: 5.0 (0.25)                    → 3
    1.0, 2.0 → equal stamps                                  → 1, 2
    4.0   → 3.0 and 5.0 both 1.0 away > max_dt               → -1
    2.5   → 2.0 and 3.0 both 0.5 away > max_dt               → -1
    """
    q = np.array([1.25, 1.375, 1.625, 2.75, 0.75, 5.25, 1.0, 2.0, 4.0, 2.5])
    idx = associate_nearest(q, REF, 0.375)
    assert idx.dtype == np.int64
    assert idx.tolist() == [1, 1, 2, 0, 1, 3, 1, 2, -1, -1]


def test_associate_nearest_ties_go_to_the_earlier_stamp():
    """Equidistant neighbours (max_dt = 1): 1.5 → 1.0 (index 1), 2.5 → 2.0 (index 2),
    4.0 → 3.0 (index 0), the earlier stamp each time."""
    assert associate_nearest(np.array([1.5, 2.5, 4.0]), REF, 1.0).tolist() == [1, 2, 0]


def test_associate_nearest_just_outside_the_tolerance():
    """0.25 away with max_dt just below 0.25 → -1; with a one-element reference the only stamp
    is both neighbours; an empty reference associates nothing."""
    assert associate_nearest(np.array([1.25]), REF, 0.25 - 1e-12).tolist() == [-1]
    assert associate_nearest(np.array([0.5, 1.5, 9.0]), np.array([1.0]), 0.5).tolist() == [0, 0, -1]
    assert associate_nearest(np.array([1.0, 2.0]), np.array([]), 10.0).tolist() == [-1, -1]


def test_tum_keeps_a_frame_whose_lower_stamp_is_near(tmp_path):
    """rgb stamps 1.25, 2.75, 4.0 against ground truth at 1.0, 2.0, 3.0, 5.0 (tx = 10·stamp),
    max_dt = 0.375: frame 0 ↔ 1.0 (the upper 2.0 is out of tolerance), frame 1 ↔ 3.0,
    frame 2 has none (1.0 away from 3.0 and 5.0) and is dropped."""
    root = tmp_path / "tum"
    root.mkdir()
    (root / "rgb.txt").write_text("# timestamp filename\n" + "".join(
        f"{t} rgb/{t}.png\n" for t in (1.25, 2.75, 4.0)))
    (root / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n" + "".join(
        f"{t} {10 * t} 0 0 0 0 0 1\n" for t in (1.0, 2.0, 3.0, 5.0)))
    (root / "calib.txt").write_text("500 500 320 240\n")
    seq = load_sequence(root, max_dt=0.375)
    assert len(seq) == 2 and seq.meta["dropped_unassociated"] == 1
    assert seq.timestamps.tolist() == [1.25, 2.75]
    assert seq.poses[:, 0, 3].tolist() == [10.0, 30.0]
    assert [p.name for p in seq.image_paths] == ["1.25.png", "2.75.png"]


def test_timestamps_or_indices(tmp_path):
    """No file → frame index × default_dt; a file → its first column (count checked)."""
    assert timestamps_or_indices(tmp_path / "none.txt", 4, 0.125).tolist() == [0.0, 0.125, 0.25, 0.375]
    (tmp_path / "times.txt").write_text("# t\n0.5\n1.5 99\n")
    assert timestamps_or_indices(tmp_path / "times.txt", 2, 0.1).tolist() == [0.5, 1.5]
    with pytest.raises(ValueError, match="2 timestamps but 3 images"):
        timestamps_or_indices(tmp_path / "times.txt", 3, 0.1)


# --------------------------------------------------------------------------- sub-sequences
def _seq(n=7, meta=None):
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = np.arange(n)            # centre x = frame index
    return Sequence("s", [Path(f"{i:02d}.png") for i in range(n)], np.eye(3), poses,
                    np.arange(n) * 0.5, "test", meta=dict(meta or {}))


def _frames(seq):
    """The original frame index of every frame (from the path, the pose and the stamp)."""
    by_path = [int(p.stem) for p in seq.image_paths]
    assert by_path == seq.poses[:, 0, 3].astype(int).tolist() == (seq.timestamps * 2).astype(int).tolist()
    return by_path


def test_every_takes_frames_0_step_2step():
    """7 frames, step 3 → frames 0, 3, 6 (⌈7/3⌉ = 3), frame_step 3; again with step 2 →
    frames 0, 6 and frame_step 3·2 = 6; step 1 is the sequence itself."""
    s = _seq()
    e3 = s.every(3)
    assert _frames(e3) == [0, 3, 6] and e3.meta["frame_step"] == 3
    e6 = e3.every(2)
    assert _frames(e6) == [0, 6] and e6.meta["frame_step"] == 6
    assert _frames(s.every(2)) == [0, 2, 4, 6]
    assert s.every(1) is s and "frame_step" not in s.meta
    assert _frames(s.every(7)) == [0] and _frames(s.every(10)) == [0]
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError):
            s.every(bad)


def test_skip_drops_exactly_the_first_frames():
    """skip(2) of 7 → frames 2..6; skip(6) → frame 6 only; skip(0) is the sequence; skipping
    all 7 (or more, or a negative count) raises."""
    s = _seq(meta={"frame_step": 2})
    assert _frames(s.skip(2)) == [2, 3, 4, 5, 6] and s.skip(2).meta == {"frame_step": 2}
    assert _frames(s.skip(6)) == [6]
    assert s.skip(0) is s
    for bad in (7, 8, -1):
        with pytest.raises(ValueError):
            s.skip(bad)


def test_head_keeps_exactly_the_first_frames():
    """head(3) → frames 0, 1, 2; head(1) → frame 0; head(7), head(9), head(None) → the
    sequence itself; head(0) raises."""
    s = _seq()
    assert _frames(s.head(3)) == [0, 1, 2] and _frames(s.head(1)) == [0]
    assert s.head(7) is s and s.head(9) is s and s.head(None) is s
    with pytest.raises(ValueError):
        s.head(0)
    # composed: skip 2, every 2nd, first 2 → frames 2, 4
    assert _frames(s.skip(2).every(2).head(2)) == [2, 4]
