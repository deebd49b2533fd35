"""pytest-benchmark suite: featureness cost vs the detectors it filters (ratios in one run)."""
from __future__ import annotations

import pytest

import pixer_cv
from pixer_cv import Pixer, features

SIZES = ["1241x376", "752x480", "640x480"]
DETECTORS = list(features.HANDCRAFTED)


def _timed(benchmark, fn, *args):
    """Benchmark ``fn(*args)`` after 20 untimed calls (thread pools, allocator and caches warm;
    the machine itself is warmed once per run by ``conftest._warm_machine``)."""
    for _ in range(20):
        fn(*args)
    return benchmark(fn, *args)


def _model(backend: str, pixer, **kwargs):
    """The shipped model on ``backend`` (``default`` = from_pretrained's auto: the int8 graph)."""
    if backend == "torch":
        return pixer
    from pixer_cv.runtime.weights import manifest

    if "default" not in manifest():
        return Pixer(weights=pixer.net.state_dict(), backend="onnxruntime", **kwargs)
    return Pixer.from_pretrained(backend="auto" if backend == "default" else backend, **kwargs)


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("backend", ["default", "onnxruntime", "torch", "cv2.dnn", "torch-bf16",
                                     "torch-channels-last"])
def test_featureness(benchmark, frames, pixer, size, backend):
    """``default`` = ``Pixer.from_pretrained()`` (onnxruntime on the shipped int8 graph)."""
    benchmark.group = f"featureness-{size}"
    if backend not in ("default", "onnxruntime") and size != "1241x376":
        pytest.skip("other backends are timed at the KITTI size only")
    _timed(benchmark, _model(backend, pixer).featureness, frames[size])


@pytest.mark.parametrize("scale", [0.5])
def test_featureness_half_scale(benchmark, frames, pixer, scale):
    benchmark.group = "featureness-1241x376"
    _timed(benchmark, _model("default", pixer, inference_scale=scale).featureness, frames["1241x376"])


@pytest.mark.parametrize("variant", ["bare", "wrapped", "wrapped-spread", "pixer", "pixer-half",
                                     "pixer-fp32", "pixer-sequential", "pixer-torch"])
@pytest.mark.parametrize("name", DETECTORS)
def test_detect_and_compute(benchmark, frames, pixer, name, variant):
    """``wrapped`` = ``pixer_cv.wrap(det)``'s defaults (issue #46: the count-preserving
    no-learning 32-px spread, over-detection included, no network); ``wrapped-spread``: the same
    policy spelled out (``spread:keep=1,pool=1.5,rank=response``); ``pixer``: PIXER's
    learned choice (``policy="pixer"``: shipped int8 graph on onnxruntime, network concurrent
    with the detector); ``-half``: ``spread:0.5,pool=1`` (no over-detection, half the
    keypoints, S-ranked); ``-fp32``: the float graph on onnxruntime; ``-sequential``:
    concurrent=False; ``-torch``: torch backend."""
    benchmark.group = f"detectAndCompute-{name}-1241x376"
    det = features.create(name)
    if variant == "wrapped":
        det = pixer_cv.wrap(det)
    elif variant == "wrapped-spread":
        det = pixer_cv.wrap(det, policy="spread:keep=1,pool=1.5,rank=response")
    elif variant != "bare":
        backend = {"pixer-torch": "torch", "pixer-fp32": "onnxruntime"}.get(variant, "default")
        policy = "spread:0.5,pool=1" if variant == "pixer-half" else "pixer"
        det = pixer_cv.wrap(det, model=_model(backend, pixer), policy=policy,
                            concurrent=variant != "pixer-sequential")
    _timed(benchmark, det.detectAndCompute, frames["1241x376"], None)


@pytest.mark.parametrize("variant", ["bare", "wrapped"])
def test_cold_start(benchmark, variant):
    """A fresh process: ``import cv2`` (and ``pixer_cv``), build ORB-2000 (wrapped with the
    default), one ``detectAndCompute`` on a KITTI frame; the process's wall time (per round)."""
    import subprocess
    import sys

    from pixer_cv.data.sequences import sample_path

    frame = str(sample_path() / "images" / "000000.png")
    code = ("import cv2\n" + ("import pixer_cv\n" if variant == "wrapped" else "")
            + f"img = cv2.imread({frame!r}, cv2.IMREAD_GRAYSCALE)\n"
            + ("det = pixer_cv.wrap(cv2.ORB_create(2000))\n" if variant == "wrapped" else "det = cv2.ORB_create(2000)\n")
            + "kps, des = det.detectAndCompute(img, None)\nassert len(kps) == 2000\n")
    benchmark.group = "cold-start-ORB"
    benchmark.pedantic(lambda: subprocess.run([sys.executable, "-c", code], check=True), rounds=10, iterations=1,
                       warmup_rounds=2)


def test_batch_throughput(benchmark, frames, pixer):
    benchmark.group = "batch-8x640x480"
    batch = [frames["640x480"]] * 8
    benchmark(pixer.featureness_batch, batch)


def test_single_throughput(benchmark, frames, pixer):
    benchmark.group = "batch-8x640x480"
    batch = [frames["640x480"]] * 8
    benchmark(lambda: [pixer.featureness(b) for b in batch])


@pytest.mark.parametrize("variant", ["bare", "wrapped", "pixer", "pixer-half"])
def test_vo_frames(benchmark, pixer, variant):
    """Whole VO run over the first 30 frames of the bundled sample (per-frame = total / 30)."""
    from pixer_cv.data.sequences import load_sequence, sample_path
    from pixer_cv.eval.vo import run_vo

    benchmark.group = "vo-30-frames-ORB"
    seq = load_sequence(sample_path(), max_frames=30)
    model = _model("default", pixer)

    def run():  # wrapped: wrap()'s defaults; pixer: PIXER's learned choice, network concurrent
        det = features.create("ORB")
        if variant == "wrapped":
            det = pixer_cv.wrap(det)
        elif variant != "bare":
            det = pixer_cv.wrap(det, model=model,
                                policy="spread:0.5,pool=1" if variant == "pixer-half" else "pixer")
        return run_vo(seq, det)

    benchmark.pedantic(run, rounds=3, iterations=1)


@pytest.mark.parametrize("name", ["FAST", "GFTT"])
@pytest.mark.parametrize("variant", ["bare", "wrapped", "pixer"])
def test_klt_vo_frames(benchmark, pixer, variant, name):
    """KLT-tracking VO over the first 30 frames of the bundled sample (re-detect below 1500
    tracks; per-frame = total / 30): a detector that keeps fewer keypoints re-detects more."""
    from pixer_cv.data.sequences import load_sequence, sample_path
    from pixer_cv.eval.klt import run_klt_vo

    benchmark.group = f"klt-vo-30-frames-{name}"
    seq = load_sequence(sample_path(), max_frames=30)
    model = _model("default", pixer)

    def run():
        det = features.create(name)
        if variant == "wrapped":
            det = pixer_cv.wrap(det)
        elif variant == "pixer":
            det = pixer_cv.wrap(det, model=model, policy="pixer")
        return run_klt_vo(seq, det)

    benchmark.pedantic(run, rounds=3, iterations=1)


@pytest.mark.parametrize("name", ["SILK", "XFEAT", "SUPERPOINT", "ALIKED", "DISK", "ORB"])
def test_adapter_640x480(benchmark, frames, name):
    """CPU time per 640×480 frame of each learned adapter (ORB for reference)."""
    benchmark.group = "adapters-640x480"
    try:
        if name == "ORB":
            det = features.create(name, nfeatures=2000)
        elif name == "SUPERPOINT":  # random weights: the network's cost does not depend on them
            det = features.create(name, max_keypoints=2000, allow_random=True)
        else:
            det = features.create(name, max_keypoints=2000)
    except ImportError as exc:
        pytest.skip(str(exc))
    img = frames["640x480"]

    def run():
        if hasattr(det, "_cache"):
            det._cache = (None, None, None)   # time the network, not the per-image cache
        return det.detectAndCompute(img, None)

    benchmark.pedantic(run, rounds=3 if name in ("DISK", "ALIKED") else 10, iterations=1, warmup_rounds=1)
