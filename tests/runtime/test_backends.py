"""All inference backends agree with torch to ≤ 1e-4; ONNX export CLI."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pixer_cv.runtime import Pixer, save_weights


@pytest.mark.parametrize("backend", ["onnxruntime", "cv2.dnn"])
def test_backends_agree_with_torch(backend, kitti_frame, camera, random_pixer):
    if backend == "onnxruntime":
        pytest.importorskip("onnxruntime")
    other = Pixer(weights=random_pixer.net.state_dict(), backend=backend)
    for img in (kitti_frame, camera, camera[:101, :77]):
        p0, u0 = random_pixer.maps(img)
        p1, u1 = other.maps(img)
        assert np.abs(p1 - p0).max() <= 1e-4 and np.abs(u1 - u0).max() <= 1e-4
    f0 = random_pixer.featureness_batch([camera, camera])
    f1 = other.featureness_batch([camera, camera])
    assert np.abs(f1[1].prob - f0[1].prob).max() <= 1e-4


def test_unknown_backend(random_pixer):
    with pytest.raises(ValueError, match="unknown backend"):
        Pixer(backend="tensorrt")


def test_export_cli(tmp_path, random_pixer):
    pytest.importorskip("onnx")
    import onnx

    from pixer_cv.cli import main

    w = save_weights(tmp_path / "w.pt", "lite", random_pixer.net.state_dict())
    assert main(["export", "--weights", str(w), "--onnx", str(tmp_path / "m.onnx")]) == 0
    model = onnx.load(str(tmp_path / "m.onnx"))
    onnx.checker.check_model(model)
    assert [o.name for o in model.graph.output] == ["prob", "uncertainty"]
    assert main(["export", "--weights", str(w), "--onnx", str(tmp_path / "x.onnx"), "--height", "30"]) == 2


def test_auto_backend_prefers_onnxruntime():
    from pixer_cv.runtime.backends import resolve_backend

    expected = "onnxruntime" if importlib.util.find_spec("onnxruntime") else "torch"
    assert resolve_backend("auto") == expected
    assert Pixer(backend="auto").backend_name == expected
    assert resolve_backend("cv2.dnn") == "cv2.dnn"


@pytest.mark.parametrize("backend", ["onnxruntime", "cv2.dnn"])
def test_shipped_onnx_graph_matches_shipped_weights(backend, kitti_frame, camera):
    """The packaged .onnx is the packaged .pt: same maps to ≤ 1e-4 on real images."""
    if backend == "onnxruntime":
        pytest.importorskip("onnxruntime")
    ref = Pixer.from_pretrained(backend="torch")
    fast = Pixer.from_pretrained(backend=backend)
    assert fast.backend_name == backend and not fast.is_random
    for img in (kitti_frame, camera):
        p0, u0 = ref.maps(img)
        p1, u1 = fast.maps(img)
        assert np.abs(p1 - p0).max() <= 1e-4 and np.abs(u1 - u0).max() <= 1e-4
    # the torch network is still reachable (loaded lazily from the .pt)
    assert sum(p.numel() for p in fast.net.parameters()) == sum(p.numel() for p in ref.net.parameters())


_TORCH_FREE = r"""
import sys
sys.modules["torch"] = None          # any `import torch` now raises ImportError
import json, cv2, numpy as np, pixer_cv
from pixer_cv import policies
img = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)
orb = pixer_cv.wrap(cv2.ORB_create(1000), policy=policies.Spread(keep=0.5, pool=1))
kps, desc = orb.detectAndCompute(img, None)
p_dnn = pixer_cv.Pixer.from_onnx(sys.argv[2], backend="cv2.dnn").maps(img)[0]
np.save(sys.argv[3], np.stack([orb.last_featureness.prob, p_dnn]))
try:
    pixer_cv.Pixer()
    err = ""
except ImportError as exc:
    err = str(exc)
print(json.dumps({"n": len(kps), "desc": list(desc.shape), "backend": orb.pixer.backend_name,
                  "torch": sys.modules["torch"] is None, "err": err}))
"""


def test_inference_runs_without_torch(tmp_path, kitti_frame):
    """wrap() with the shipped model imports no torch: onnxruntime on the shipped int8 graph
    (the default) or cv2.dnn on the float .onnx."""
    pytest.importorskip("onnxruntime")
    import cv2

    from pixer_cv.runtime.weights import pretrained_path

    frame = tmp_path / "frame.png"
    cv2.imwrite(str(frame), kitti_frame)
    onnx_path, _ = pretrained_path("default", kind="onnx")
    out = subprocess.run([sys.executable, "-c", _TORCH_FREE, str(frame), str(onnx_path),
                          str(tmp_path / "p.npy")], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["torch"] and res["backend"] == "onnxruntime-int8"
    assert 300 <= res["n"] <= 700 and res["desc"] == [res["n"], 32]
    assert "PyTorch" in res["err"]  # a clear message when a torch-only path is asked for
    maps = np.load(tmp_path / "p.npy")
    ref = Pixer.from_pretrained(backend="torch").maps(kitti_frame)[0]
    err = np.abs(maps[0] - ref).max()
    assert err <= 0.05, (err, __import__('pixer_cv.runtime.cpu', fromlist=['isa_summary']).isa_summary())  # int8 (bounds in test_quantize.py)
    assert np.abs(maps[1] - ref).max() <= 1e-4


def test_from_onnx_errors(tmp_path, random_pixer):
    pytest.importorskip("onnxruntime")
    from pixer_cv.runtime.onnx import export_onnx

    with pytest.raises(FileNotFoundError, match="not found"):
        Pixer.from_onnx(tmp_path / "missing.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"\x08\x01garbage" * 10)
    with pytest.raises(ValueError, match="could not load"):
        Pixer.from_onnx(tmp_path / "junk.onnx", backend="onnxruntime")
    with pytest.raises(ValueError, match="ONNX backend"):
        Pixer.from_onnx(tmp_path / "junk.onnx", backend="torch")
    data = export_onnx(random_pixer.net)
    with pytest.raises(ValueError, match="preset 'lite'"):
        Pixer.from_onnx(data, preset="silk-vgg4", backend="onnxruntime")
    p = Pixer.load(_write(tmp_path / "ok.onnx", data), backend="onnxruntime")
    img = np.random.default_rng(0).integers(0, 255, (64, 80), dtype=np.uint8)
    assert np.abs(p.maps(img)[0] - random_pixer.maps(img)[0]).max() <= 1e-4
    with pytest.raises(ValueError, match="ONNX only"):
        p.net


def _write(path, data):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("backend,tol", [("torch-channels-last", 1e-4), ("torch-bf16", 0.05)])
def test_torch_variants(backend, tol, kitti_frame, random_pixer):
    """channels_last is exact; bf16 autocast is approximate (its error is bounded here and
    reported in the README)."""
    other = Pixer(weights=random_pixer.net.state_dict(), backend=backend)
    p0, u0 = random_pixer.maps(kitti_frame)
    p1, u1 = other.maps(kitti_frame)
    assert p1.dtype == np.float32
    assert np.abs(p1 - p0).max() <= tol and np.abs(u1 - u0).max() <= tol
