"""Pixer runtime: I/O contract, conversions, determinism, batching, weight files."""
from __future__ import annotations

import os
import pickle

import cv2
import numpy as np
import pytest
import torch

from pixer_cv.model import build_model
from pixer_cv.policies import Fixed, Spread, apply_policy
from pixer_cv.runtime import Pixer, save_weights
from pixer_cv.runtime import weights as weights_mod


@pytest.mark.parametrize("shape", [(376, 1241), (480, 752), (33, 47), (1, 1), (512, 512)])
def test_maps_have_image_size_dtype_and_range(shape, random_pixer):
    img = np.random.default_rng(0).integers(0, 255, shape, dtype=np.uint8)
    f = apply_policy(Fixed(0.0, 0.5), random_pixer.featureness(img))
    for m in (f.prob, f.uncertainty):
        assert m.shape == shape and m.dtype == np.float32
        assert m.min() >= 0 and m.max() <= 1
    assert f.mask.shape == shape and f.mask.dtype == np.uint8
    assert set(np.unique(f.mask)) <= {0, 255}
    expected = ((f.prob >= 0) & (f.uncertainty <= 0.5)).astype(np.uint8) * 255
    assert np.array_equal(f.mask, expected)


def test_equation_one_thresholds(camera, ramp_pixer):
    f = apply_policy(Fixed(0.5, 0.25), ramp_pixer.featureness(camera))
    h, w = camera.shape
    assert f.mask[:, : w // 2 - 1].max() == 0          # P < p_t on the left
    assert f.mask[h // 4 + 2 :, :].max() == 0           # U > σ_t below the first quarter
    assert f.mask[: h // 4 - 1, w // 2 + 1 :].min() == 255
    assert abs(f.keep_fraction - 0.125) < 0.01


def test_input_conversions_agree(astronaut_bgr, random_pixer):
    grey = cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2GRAY)
    base = random_pixer.maps(grey)[0]
    from_bgr = random_pixer.maps(astronaut_bgr)[0]
    from_bgra = random_pixer.maps(cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2BGRA))[0]
    from_u16 = random_pixer.maps(grey.astype(np.uint16) * 257)[0]
    from_f32 = random_pixer.maps(grey.astype(np.float32) / 255)[0]
    from_hw1 = random_pixer.maps(grey[:, :, None])[0]
    # BGR→grey in float vs uint8 rounding differs by < 0.5 grey level
    for other in (from_bgr, from_bgra):
        assert np.abs(other - base).max() < 2e-2
    for other in (from_u16, from_f32, from_hw1):
        assert np.abs(other - base).max() < 1e-4


def test_non_contiguous_and_readonly_inputs(camera, random_pixer):
    view = camera[::-1, ::2]
    ro = camera.copy()
    ro.setflags(write=False)
    assert np.array_equal(random_pixer.maps(view)[0], random_pixer.maps(np.ascontiguousarray(view))[0])
    assert np.array_equal(random_pixer.maps(ro)[0], random_pixer.maps(camera)[0])


@pytest.mark.parametrize("bad, exc, match", [
    (np.zeros((10, 10), np.int32), TypeError, "dtype"),
    (np.zeros((10, 10), bool), TypeError, "dtype"),
    (np.zeros((0, 10), np.uint8), ValueError, "empty"),
    (np.full((10, 10), np.nan, np.float32), ValueError, "NaN"),
    (np.full((10, 10), 200.0, np.float32), ValueError, r"\[0, 1\]"),
    (np.zeros((2, 3, 10, 10), np.uint8), ValueError, "shape"),
    (np.zeros((10, 10, 2), np.uint8), ValueError, "shape"),
    ([[0, 1]], TypeError, "numpy"),
])
def test_bad_images_raise_clear_errors(bad, exc, match, random_pixer):
    with pytest.raises(exc, match=match):
        random_pixer.featureness(bad)


def test_bad_thresholds_and_options(camera, random_pixer):
    for kw in ({"p_t": -0.1}, {"sigma_t": 1.1}, {"sigma_t": float("nan")}):
        with pytest.raises(ValueError):
            Fixed(**kw)
    with pytest.raises(TypeError):
        Fixed(p_t="0.1")
    with pytest.raises(TypeError):  # the runtime takes no thresholds: it makes maps only
        random_pixer.featureness(camera, 0.0, 0.1)
    with pytest.raises(ValueError, match="normalisation"):
        random_pixer.featureness(camera, normalize="zscore")
    with pytest.raises(ValueError, match="inference_scale"):
        Pixer(inference_scale=0)


def test_minmax_normalisation(camera, random_pixer):
    f = random_pixer.featureness(camera, normalize="minmax")
    assert f.prob.min() == 0.0 and abs(f.prob.max() - 1.0) < 1e-6


def test_deterministic_and_batch_equals_single(camera, kitti_frame, random_pixer):
    a = random_pixer.featureness(kitti_frame)
    b = random_pixer.featureness(kitti_frame)
    assert np.array_equal(a.prob, b.prob) and np.array_equal(a.uncertainty, b.uncertainty)
    batch = random_pixer.featureness_batch([camera, kitti_frame, camera])
    assert np.allclose(batch[1].prob, a.prob, atol=1e-6)
    assert np.allclose(batch[0].prob, batch[2].prob, atol=1e-6)
    with pytest.raises(TypeError):
        random_pixer.featureness_batch(camera)


def test_inference_scale_is_close_to_full_scale(kitti_frame, random_pixer):
    half = Pixer(weights=random_pixer.net.state_dict(), inference_scale=0.5)
    p_full = random_pixer.maps(kitti_frame)[0]
    p_half = half.maps(kitti_frame)[0]
    assert p_half.shape == p_full.shape
    assert np.corrcoef(p_half.ravel(), p_full.ravel())[0, 1] > 0.5


def test_weight_file_round_trip_and_errors(tmp_path, camera):
    torch.manual_seed(1)
    net = build_model("lite")
    path = save_weights(tmp_path / "w.pt", "lite", net.state_dict(), {"note": "test"})
    p = Pixer.load(path)
    assert p.meta["note"] == "test" and not p.is_random
    ref = Pixer(weights=net.state_dict())
    assert np.array_equal(p.maps(camera)[0], ref.maps(camera)[0])
    with pytest.raises(ValueError, match="preset 'lite', not 'silk-vgg4'"):
        Pixer(preset="silk-vgg4", weights=path)
    vgg = save_weights(tmp_path / "vgg.pt", "lite", build_model("silk-vgg4").state_dict())
    with pytest.raises(ValueError, match="does not match the 'lite' architecture"):
        Pixer.load(vgg)
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        Pixer.load(tmp_path / "missing.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ValueError, match="truncated.pt"):
        Pixer.load(truncated)
    foreign = tmp_path / "foreign.pt"
    torch.save({"a": torch.zeros(1)}, foreign)
    with pytest.raises(ValueError, match="not a pixer_cv weight file"):
        Pixer.load(foreign)


class _Exploit:
    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_pickle_is_not_executed(tmp_path):
    marker = tmp_path / "pwned"
    _Exploit.marker = str(marker)
    evil = tmp_path / "evil.pt"
    with open(evil, "wb") as f:
        pickle.dump({"format": "pixer_cv.weights/1", "x": _Exploit()}, f)
    with pytest.raises(ValueError, match="evil.pt"):
        Pixer.load(evil)
    assert not marker.exists()


def test_pretrained_checks_sha256(tmp_path, monkeypatch):
    torch.manual_seed(2)
    path = save_weights(tmp_path / "w.pt", "lite", build_model("lite").state_dict())
    monkeypatch.setattr(weights_mod, "_weights_dir", lambda: tmp_path)
    (tmp_path / "manifest.json").write_text(
        '{"default": {"file": "w.pt", "preset": "lite", "sha256": "%s"}}' % weights_mod.sha256_of(path))
    assert not Pixer.from_pretrained().is_random
    with pytest.raises(ValueError, match="no pretrained PIXER weights named 'other'"):
        Pixer.from_pretrained("other")
    (tmp_path / "manifest.json").write_text(
        '{"default": {"file": "w.pt", "preset": "lite", "sha256": "%s"}}' % ("0" * 64))
    with pytest.raises(ValueError, match="sha256"):
        Pixer.from_pretrained()


def test_shipped_default_weights_load_and_are_checked():
    entries = weights_mod.manifest()
    if "default" not in entries:
        pytest.skip("this build ships no trained weights yet")
    p = Pixer.from_pretrained()
    assert p.config.name == entries["default"]["preset"] and not p.is_random


def test_bit_identical_across_processes(kitti_frame):
    """Same image → bit-identical P/U/F in another process (same backend, same threads)."""
    import hashlib
    import subprocess
    import sys

    from pixer_cv.runtime.weights import manifest

    if "default" not in manifest():
        pytest.skip("no shipped weights")
    torch.set_num_threads(1)
    f = Pixer.from_pretrained().featureness(kitti_frame)
    here = hashlib.sha256(f.prob.tobytes() + f.uncertainty.tobytes() + f.mask.tobytes()).hexdigest()
    np.save(os.path.join(os.environ.get("TMPDIR", "/tmp"), "pixer_det_frame.npy"), kitti_frame)
    code = ("import hashlib, os, numpy as np, torch; torch.set_num_threads(1); from pixer_cv import Pixer; "
            "img = np.load(os.path.join(os.environ.get('TMPDIR', '/tmp'), 'pixer_det_frame.npy')); "
            "f = Pixer.from_pretrained().featureness(img); "
            "print(hashlib.sha256(f.prob.tobytes() + f.uncertainty.tobytes() + f.mask.tobytes()).hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == here


def test_lazy_maps_sample_like_the_full_maps(kitti_frame, camera, random_pixer):
    """Keypoint-level policies skip the full-size maps; at() on the coarse maps gives the
    values of the full maps (and the maps themselves appear on first access)."""

    rng = np.random.default_rng(0)
    for img in (kitti_frame, camera[:101, :77]):
        lazy = apply_policy(Spread(n=100, pool=1), random_pixer.featureness(img))
        full = random_pixer.featureness(img)
        h, w = img.shape[:2]
        pts = np.column_stack([rng.uniform(-3, w + 3, 500), rng.uniform(-3, h + 3, 500)])
        p0, u0, _ = full.at(pts)
        p1, u1, keep = lazy.at(pts)
        assert keep.all() and lazy.mask.shape == (h, w)
        assert np.abs(p1 - p0).max() <= 1e-5 and np.abs(u1 - u0).max() <= 1e-5
        assert np.array_equal(lazy.prob, full.prob) and np.array_equal(lazy.uncertainty, full.uncertainty)


def test_coarse_sampling_at_sub_pixel_keypoints_matches_an_independent_resize():
    """CoarseMaps.at at the pixels of sub-pixel keypoints (the pixel-centre rule) equals the
    full map made by cv2.resize (INTER_LINEAR, half-pixel centres) and cropped, looked up at
    those pixels: a 10 × 15 map of a padded 40 × 60 input, image 37 × 58."""
    import cv2 as _cv2

    from pixer_cv.runtime.pixer import CoarseMaps
    from pixer_cv.runtime.preprocess import pixel_index

    rng = np.random.default_rng(3)
    prob = rng.random((10, 15), dtype=np.float32)
    unc = rng.random((10, 15), dtype=np.float32)
    full = lambda m: _cv2.resize(m, (60, 40), interpolation=_cv2.INTER_LINEAR)[:37, :58]  # noqa: E731
    coarse = CoarseMaps(prob, unc, (40, 60), (37, 58), full, True)
    pts = np.column_stack([rng.uniform(-0.49, 57.49, 200), rng.uniform(-0.49, 36.49, 200)])
    pts[:4] = [[0.5, 0.5], [-0.49, 36.49], [57.49, 0.0], [12.5, 7.5]]  # .5 rounds up, corners
    rows, cols = pixel_index(pts, (37, 58))
    assert rows.tolist()[:4] == [1, 36, 0, 8] and cols.tolist()[:4] == [1, 0, 57, 13]
    p_at, u_at = coarse.at(rows, cols)
    assert np.allclose(p_at, full(prob)[rows, cols], atol=1e-6)
    assert np.allclose(u_at, full(unc)[rows, cols], atol=1e-6)
