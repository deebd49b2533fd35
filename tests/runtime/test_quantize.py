"""int8 quantisation: the shipped int8 graph stays close to float32 on real images; quantising
another model works end to end; clear errors where no int8 graph exists."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import pixer_cv
from pixer_cv.runtime import Pixer
from pixer_cv.runtime.backends import ModelSource
from pixer_cv.runtime.cpu import isa_summary

pytest.importorskip("onnxruntime")


@pytest.fixture(scope="module")
def pair():
    return Pixer.from_pretrained(), Pixer.from_pretrained(backend="onnxruntime")


def test_auto_runs_the_shipped_int8_graph(pair):
    int8, fp32 = pair
    assert int8.backend_name == "onnxruntime-int8"
    assert fp32.backend_name == "onnxruntime"


def test_int8_maps_close_to_float(pair, kitti_frame, camera):
    int8, fp32 = pair
    for img in (kitti_frame, camera):
        p8, u8 = int8.maps(img)
        p32, u32 = fp32.maps(img)
        dp, du = np.abs(p8 - p32), np.abs(u8 - u32)
        assert dp.max() <= 0.10 and dp.mean() <= 0.005, (dp.max(), dp.mean(), isa_summary())
        assert du.max() <= 0.12 and du.mean() <= 0.012, (du.max(), du.mean(), isa_summary())
        assert not np.allclose(p8, p32, atol=1e-6)  # really a different (quantised) graph


def test_int8_keeps_almost_the_same_keypoints(pair, kitti_frame):
    """A 1000-keypoint budget ranked by P·(1−U) on a real KITTI frame (S decides every pick)."""
    int8, fp32 = pair
    k8, d8 = pixer_cv.wrap(cv2.ORB_create(2000), model=int8, policy="spread:1000,pool=1").detectAndCompute(kitti_frame, None)
    k32, _ = pixer_cv.wrap(cv2.ORB_create(2000), model=fp32, policy="spread:1000,pool=1").detectAndCompute(kitti_frame, None)
    assert len(k8) == len(k32) == 1000 and d8.shape == (1000, 32)
    same = {k.pt for k in k8} & {k.pt for k in k32}
    assert len(same) >= 0.95 * len(k32), (len(same), isa_summary())


def test_shipped_int8_weights_cannot_saturate_without_vnni():
    """Every int8 weight of the shipped graph is 7-bit (|w| ≤ 64, reduce_range): the int16
    pair sums of AVX2's u8×s8 multiply (2 · 255 · 64 = 32 640) cannot saturate, so CPUs with
    and without VNNI compute the same integers."""
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    from pixer_cv.runtime.quantize import WEIGHT_RANGE
    from pixer_cv.runtime.weights import pretrained_path

    model = onnx.load(str(pretrained_path("default", kind="int8")[0]))
    weights = [numpy_helper.to_array(t) for t in model.graph.initializer if t.data_type == onnx.TensorProto.INT8]
    assert weights, "no int8 weights in the shipped graph"
    assert max(int(np.abs(w.astype(np.int32)).max()) for w in weights) <= WEIGHT_RANGE
    assert 2 * 255 * WEIGHT_RANGE <= 32767


def test_quantize_another_model(tmp_path, camera, kitti_frame):
    """Quantise the float32 net of the shipped weights anew (spatially varying maps, so the
    bound below measures quantisation, not a constant output)."""
    pytest.importorskip("onnx")
    import onnx

    from pixer_cv.runtime.onnx import export_onnx
    from pixer_cv.runtime.quantize import is_quantized, quantize_onnx

    trained = Pixer.from_pretrained(backend="torch")
    fp32 = export_onnx(trained.net)
    data = quantize_onnx(fp32, [camera, kitti_frame], out=tmp_path / "m.int8.onnx")
    assert is_quantized(data) and not is_quantized(fp32)
    meta = {p.key: p.value for p in onnx.load_from_string(data).metadata_props}
    assert meta["pixer_cv.preset"] == "lite" and meta["pixer_cv.quantized"] == "int8"
    q = Pixer.from_onnx(tmp_path / "m.int8.onnx")
    assert q.backend_name == "onnxruntime-int8"
    for img in (camera, kitti_frame):
        p0, _ = trained.maps(img)
        p1, _ = q.maps(img)
        assert p0.std() > 0.05                      # a real map, not a constant
        assert np.abs(p1 - p0).mean() <= 0.01 and np.abs(p1 - p0).max() <= 0.15


def test_quantize_errors(tmp_path, random_pixer):
    from pixer_cv.runtime.quantize import calibration_images, quantize_onnx

    with pytest.raises(ValueError, match="needs a quantised graph"):
        Pixer(weights=random_pixer.net.state_dict(), backend="onnxruntime-int8")
    with pytest.raises(ValueError, match="needs a quantised graph"):
        ModelSource(onnx=b"x").int8_bytes()
    with pytest.raises(FileNotFoundError, match="not found"):
        calibration_images(tmp_path / "missing")
    (tmp_path / "notes.txt").write_text("no images here")
    with pytest.raises(FileNotFoundError, match="no readable images"):
        calibration_images(tmp_path)
    with pytest.raises(ValueError, match="count"):
        calibration_images(tmp_path, count=0)
    pytest.importorskip("onnx")
    with pytest.raises(ValueError, match="at least one"):
        quantize_onnx(b"", [])
    with pytest.raises(ValueError, match="not an ONNX graph"):
        quantize_onnx(b"\x08\x01garbage" * 10, [np.zeros((64, 64), np.uint8)])


def test_export_cli_int8(tmp_path, random_pixer, camera):
    pytest.importorskip("onnx")
    from pixer_cv.cli import main
    from pixer_cv.runtime.weights import save_weights

    w = save_weights(tmp_path / "w.pt", "lite", random_pixer.net.state_dict())
    calib = tmp_path / "calib"
    calib.mkdir()
    cv2.imwrite(str(calib / "a.png"), camera)
    cv2.imwrite(str(calib / "b.jpg"), camera[::-1])
    out = tmp_path / "m.onnx"
    assert main(["export", "--weights", str(w), "--onnx", str(out), "--int8", "--calib", str(calib)]) == 0
    assert Pixer.from_onnx(out).backend_name == "onnxruntime-int8"
    assert main(["export", "--weights", str(w), "--onnx", str(tmp_path / "x.onnx"), "--int8"]) == 2
