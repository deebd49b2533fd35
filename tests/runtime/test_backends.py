"""All inference backends agree with torch to ≤ 1e-4; ONNX export CLI."""
from __future__ import annotations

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
