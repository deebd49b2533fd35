"""Footage for calibration (issue #28): folders, sequence folders and videos; intrinsics;
cuts; clear errors; poses never part of it."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.footage import intrinsics_matrix, open_footage


def _frames(n, shape=(48, 64)):
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, shape, dtype=np.uint8) for _ in range(n)]


def test_a_folder_of_images_in_name_order_with_a_cut(tmp_path):
    imgs = _frames(6)
    for i, im in enumerate(imgs):
        cv2.imwrite(str(tmp_path / f"f{i:02d}.png"), im)
    f = open_footage(tmp_path, frames=(1, 6), stride=2)
    assert f.frame_ids == [1, 3, 5] and len(f) == 3 and f.K is None and f.intrinsics_from == "none"
    assert np.array_equal(f.image(1), imgs[3])
    with pytest.raises(IndexError):
        f.image(3)


def test_a_sequence_folder_reads_calib_and_ignores_poses(tmp_path):
    (tmp_path / "images").mkdir()
    for i, im in enumerate(_frames(3)):
        cv2.imwrite(str(tmp_path / "images" / f"{i:06d}.png"), im)
    (tmp_path / "calib.txt").write_text("100 110 32 24\n")
    (tmp_path / "poses.txt").write_text("not a pose file at all\n")  # never opened
    f = open_footage(tmp_path)
    assert f.intrinsics_from == "calib.txt" and f.K.tolist() == [[100, 0, 32], [0, 110, 24], [0, 0, 1]]
    given = open_footage(tmp_path, K=intrinsics_matrix(50.0, shape=(48, 64)))
    assert given.intrinsics_from == "given" and given.K.tolist() == [[50, 0, 32], [0, 50, 24], [0, 0, 1]]


def test_a_video_is_decoded_in_order(tmp_path):
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    if not w.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    levels = [20, 60, 100, 140, 180]
    for v in levels:
        w.write(np.full((48, 64, 3), v, np.uint8))
    w.release()
    f = open_footage(path, frames=(1, 5), stride=2)
    assert f.frame_ids == [1, 3] and f.name == "clip"
    assert [int(round(f.image(i).mean())) for i in range(2)] == pytest.approx([60, 140], abs=3)
    whole = open_footage(path)  # no cut: every frame, read to the end
    assert whole.frame_ids == [0, 1, 2, 3, 4] and not whole.truncated
    capped = open_footage(path, max_video_frames=3)  # a long video is not read into memory whole
    assert capped.frame_ids == [0, 1, 2] and capped.truncated
    with pytest.raises(ValueError, match="START:STOP"):
        open_footage(path, frames=(4, 4))


def test_bad_footage_gets_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="footage not found"):
        open_footage(tmp_path / "missing")
    with pytest.raises(ValueError, match="no images"):
        open_footage(tmp_path)
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="not a video OpenCV can open"):
        open_footage(tmp_path / "notes.txt")
    cv2.imwrite(str(tmp_path / "a.png"), _frames(1)[0])
    with pytest.raises(ValueError, match="START:STOP"):
        open_footage(tmp_path, frames=(3, 2))
    with pytest.raises(ValueError, match="stride"):
        open_footage(tmp_path, stride=0)
    with pytest.raises(ValueError, match="focal"):
        intrinsics_matrix(-1.0, shape=(4, 4))


def test_the_bundled_sample_opens_by_name(tmp_path, monkeypatch):
    """issue #47: `pixer-cv calibrate sample` takes the bundled sample every other command takes."""
    from pixer_cv.data.footage import open_footage
    from pixer_cv.data.sequences import sample_path

    monkeypatch.chdir(tmp_path)  # no folder called sample here
    f = open_footage("sample", frames=(0, 3))
    g = open_footage(str(sample_path()), frames=(0, 3))
    assert len(f) == len(g) == 3
    assert (f.image(2) == g.image(2)).all()
