"""Benchmark fixtures. Run: see README "Performance" (never part of the default test command)."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import pytest
import torch

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
torch.set_num_threads(int(os.environ.get("PIXER_BENCH_THREADS", "2")))
cv2.setNumThreads(int(os.environ.get("PIXER_BENCH_THREADS", "2")))


def _frame(seq: str, idx: int = 0):
    root = SHARED / seq / "images"
    if not root.exists():
        from pixer_cv.data.sequences import sample_path

        root = sample_path() / "images"
    files = sorted(root.iterdir())
    return cv2.imread(str(files[idx]), cv2.IMREAD_GRAYSCALE)


@pytest.fixture(scope="session")
def frames():
    kitti = _frame("kitti_00_first200")
    vamr = _frame("vamr_checkerboard_desk")
    return {"1241x376": kitti, "752x480": vamr, "640x480": cv2.resize(vamr, (640, 480))}


@pytest.fixture(scope="session")
def pixer():
    from pixer_cv import Pixer
    from pixer_cv.runtime.weights import manifest

    return Pixer.from_pretrained(backend="torch") if "default" in manifest() else Pixer(backend="torch")


@pytest.fixture(scope="session", autouse=True)
def _warm_machine(frames):
    """~3 s of the timed work before the first benchmark: the first test of a run otherwise
    measured up to 40 % slower than the same code later in the run (CPU clocks, page cache)."""
    import time

    from pixer_cv import Pixer
    from pixer_cv.runtime.weights import manifest

    if "default" not in manifest():
        return
    models = [Pixer.from_pretrained(), Pixer.from_pretrained(backend="onnxruntime")]
    orb = cv2.ORB_create(2000)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 3.0:
        for m in models:
            m.featureness(frames["1241x376"])
        orb.detectAndCompute(frames["1241x376"], None)
