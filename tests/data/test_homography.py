"""Homography pairs: the documented convention holds on real images; round trips."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pixer_cv.data.augment import photometric
from pixer_cv.data.homography import random_homography, sample_pair, warp_points
from pixer_cv.data.images import ImageFolder, list_images


def test_round_trip_and_pixel_convention(camera):
    rng = np.random.default_rng(3)
    pair = sample_pair(camera, 128, rng, pcfg=None)
    pts = rng.uniform(10, 117, (200, 2))
    back = warp_points(np.linalg.inv(pair.H_12), warp_points(pair.H_12, pts))
    assert np.abs(back - pts).max() < 1e-9
    # The convention p2 ~ H_12 p1: warping view 1 by H_12 reproduces view 2 where valid.
    warped = cv2.warpPerspective(pair.view1, pair.H_12, (128, 128), flags=cv2.INTER_LINEAR)
    ok = pair.valid2 & (cv2.warpPerspective(pair.valid1.astype(np.uint8), pair.H_12, (128, 128)) > 0)
    ok = cv2.erode(ok.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert ok.mean() > 0.3
    err = np.abs(warped - pair.view2)[ok]
    assert np.median(err) < 0.03


def test_random_homography_ranges():
    rng = np.random.default_rng(0)
    for _ in range(50):
        H = random_homography(rng)
        c = warp_points(H, np.zeros((1, 2)))
        assert np.abs(c).max() < 1e-9                 # crop centre stays the centre
        corners = warp_points(H, np.array([[-1, -1], [1, -1], [1, 1], [-1, 1.0]]))
        assert np.abs(corners).max() < 2.0            # stays near the virtual crop


def test_pair_too_small_raises():
    with pytest.raises(ValueError, match="smaller than the crop"):
        sample_pair(np.zeros((50, 50), np.uint8), 128, np.random.default_rng(0))


def test_photometric_stays_in_range(camera):
    rng = np.random.default_rng(0)
    img = camera.astype(np.float32) / 255
    for _ in range(20):
        out = photometric(img, rng)
        assert out.dtype == np.float32 and out.min() >= 0 and out.max() <= 1


def test_image_folder_split_and_errors(tmp_path, camera):
    for i in range(30):
        cv2.imwrite(str(tmp_path / f"sub{i % 3}" / f"im{i}.png") if (tmp_path / f"sub{i % 3}").mkdir(
            exist_ok=True) is None else "", camera[: 100 + i, :120])
    assert len(list_images(tmp_path)) == 30
    train, val = ImageFolder(tmp_path, "train"), ImageFolder(tmp_path, "val")
    assert len(train) + len(val) == 30 and not set(train.files) & set(val.files)
    up = ImageFolder(tmp_path, "all", min_side=256)
    assert min(up[0].shape) == 256
    with pytest.raises(FileNotFoundError):
        ImageFolder(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no images"):
        ImageFolder(tmp_path / "empty")
