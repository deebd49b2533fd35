"""Folder inference: DataLoader-fed batches equal single-image calls; shards; CLI; errors."""
from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from pixer_cv.data.sequences import sample_path
from pixer_cv.runtime.folder import ImageFiles, iter_featureness


@pytest.fixture()
def folder(tmp_path):
    src = sorted((sample_path() / "images").iterdir())[:5]
    for p in src:
        shutil.copy(p, tmp_path / p.name)
    small = cv2.imread(str(src[0]), cv2.IMREAD_GRAYSCALE)[:200, :333]  # another size: own batch
    cv2.imwrite(str(tmp_path / "zz_crop.png"), small)
    (tmp_path / "notes.txt").write_text("not an image")
    return tmp_path


@pytest.mark.parametrize("workers", [0, 2])
def test_batches_equal_single_calls(folder, random_pixer, workers):
    got = list(iter_featureness(random_pixer, folder, batch_size=4, num_workers=workers))
    assert [p.split("/")[-1] for p, _ in got] == sorted(p.name for p in folder.glob("*.png"))
    for path, feat in got:
        ref = random_pixer.featureness(cv2.imread(path, cv2.IMREAD_UNCHANGED))
        assert feat.prob.shape == ref.prob.shape
        assert np.abs(feat.prob - ref.prob).max() <= 1e-5
        assert np.array_equal(feat.mask, ref.mask)


def test_shards_cover_the_folder_once(folder):
    whole = ImageFiles(folder).files
    parts = ImageFiles(folder, shard=(0, 2)).files + ImageFiles(folder, shard=(1, 2)).files
    assert sorted(parts) == whole and len(parts) == len(set(parts)) == 6
    with pytest.raises(ValueError, match="shard"):
        ImageFiles(folder, shard=(2, 2))


def test_folder_errors(tmp_path, random_pixer, folder):
    with pytest.raises(FileNotFoundError):
        ImageFiles(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no images"):
        ImageFiles(tmp_path / "empty")
    (folder / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    with pytest.raises(ValueError, match="broken.png"):
        list(iter_featureness(random_pixer, folder))
    with pytest.raises(ValueError, match="batch_size"):
        list(iter_featureness(random_pixer, folder, batch_size=0))


def test_maps_cli_writes_and_never_overwrites(folder, tmp_path):
    from pixer_cv.cli import main
    from pixer_cv.runtime.pixer import Pixer

    out = tmp_path / "maps"
    assert main(["maps", str(folder), "--out", str(out), "--batch-size", "3", "--policy", "area-keep:0.6"]) == 0
    assert len(list(out.glob("*_F.png"))) == 6
    p16 = cv2.imread(str(out / "000000_P.png"), cv2.IMREAD_UNCHANGED)
    f8 = cv2.imread(str(out / "000000_F.png"), cv2.IMREAD_UNCHANGED)
    ref = Pixer.from_pretrained().featureness(cv2.imread(str(folder / "000000.png"), cv2.IMREAD_UNCHANGED))
    assert p16.dtype == np.uint16 and np.abs(p16 / 65535.0 - ref.prob).max() <= 1e-4
    assert abs(np.count_nonzero(f8) / f8.size - 0.6) < 0.02
    before = (out / "000000_P.png").stat().st_mtime_ns
    assert main(["maps", str(folder), "--out", str(out)]) == 2  # refuses to overwrite
    assert (out / "000000_P.png").stat().st_mtime_ns == before
    assert main(["maps", str(folder), "--out", str(out), "--overwrite", "--shard", "1/2"]) == 0
    assert main(["maps", str(folder), "--out", str(out), "--shard", "x"]) == 2


def test_maps_default_f_is_the_best_half_by_score(folder, tmp_path):
    """`pixer-cv maps` with its defaults writes an F that means something (not all-keep): the
    half of the image with the highest S; a keypoint rule (no area) is refused."""
    from pixer_cv.cli import main

    out = tmp_path / "maps"
    assert main(["maps", str(folder), "--out", str(out)]) == 0
    f8 = cv2.imread(str(out / "000000_F.png"), cv2.IMREAD_UNCHANGED)
    assert abs(np.count_nonzero(f8) / f8.size - 0.5) < 0.02
    assert main(["maps", str(folder), "--out", str(tmp_path / "m2"), "--policy", "spread:0.5"]) == 2
