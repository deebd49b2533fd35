"""int8 quantisation: the shipped int8 graph stays close to float32 on real images on any x86
CPU (the session onnxruntime builds holds only 7-bit convolutions; the tail is float);
quantising another model works end to end; clear errors where no int8 graph exists."""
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
def int8_graph():
    """The int8 graph under test: the shipped one, or the file named by PIXER_INT8_UNDER_TEST
    (to show that a graph fails these tests, e.g. the one shipped before issue #33)."""
    import os

    from pixer_cv.runtime.weights import pretrained_path

    return os.environ.get("PIXER_INT8_UNDER_TEST") or pretrained_path("default", kind="int8")[0]


def _float_graph():
    from pixer_cv.runtime.weights import pretrained_path

    return pretrained_path("default", kind="onnx")[0]


@pytest.fixture(scope="module")
def pair():
    return Pixer.from_pretrained(), Pixer.from_pretrained(backend="onnxruntime")


def test_auto_runs_the_shipped_int8_graph(pair):
    int8, fp32 = pair
    assert int8.backend_name == "onnxruntime-int8"
    assert fp32.backend_name == "onnxruntime"


def _frames_for_accuracy():
    """≥ 10 real grey images: 3 frames of the bundled KITTI sample and 11 scikit-image photos
    (indoor, outdoor, texture, text), none of which calibrated the graph."""
    from skimage import data

    from pixer_cv.data.sequences import sample_path

    files = sorted((sample_path() / "images").iterdir())[::12][:3]
    frames = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    grey = lambda rgb: cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)  # noqa: E731
    frames += [data.camera(), grey(data.astronaut()), data.coins(), data.moon(), grey(data.coffee()),
               data.brick(), data.grass(), grey(data.chelsea()), data.text(), data.page(),
               grey(data.rocket())]
    return [np.ascontiguousarray(f) for f in frames]


def _session(path, level=None):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    if level is not None:
        opts.graph_optimization_level = level
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def _run(session, img):
    from pixer_cv.model.presets import PRESETS
    from pixer_cv.runtime.preprocess import pad_for_network, to_grey_float

    x = pad_for_network(to_grey_float(img, "img"), PRESETS.get("lite"))[None, None]
    return session.run(["prob", "uncertainty"], {"image": x})


def test_int8_maps_close_to_float_over_many_images(int8_graph):
    """(c) int8 vs float over 14 images. Measured here (AVX2-only AMD EPYC, and the same
    integers on a VNNI CPU since every QLinearConv is 7-bit): max |ΔP| 0.033, mean ≤ 0.0039;
    max |ΔU| 0.104, mean ≤ 0.0097 — the bounds leave ~1.5× headroom. The graph shipped before
    issue #33 (8-bit re-quantised logit convs, u8 outputs) fails them: |ΔP| 0.092, |ΔU| 0.18."""
    fp32 = _session(_float_graph())
    q = _session(int8_graph)
    worst = np.zeros(4)
    for i, img in enumerate(_frames_for_accuracy()):
        (pf, uf), (pq, uq) = _run(fp32, img), _run(q, img)
        dp, du = np.abs(pq - pf), np.abs(uq - uf)
        worst = np.maximum(worst, [dp.max(), dp.mean(), du.max(), du.mean()])
        assert not np.allclose(pq, pf, atol=1e-6)  # really a different (quantised) graph
    assert worst[0] <= 0.05 and worst[1] <= 0.006, (worst, isa_summary())
    assert worst[2] <= 0.15 and worst[3] <= 0.015, (worst, isa_summary())


def test_int8_does_not_clip_a_high_p(int8_graph, camera):
    """(d) scikit-image's camera has float P up to 0.627; a u8 output (the graph before #33)
    clipped it at 0.537. The int8 peak is within 0.02 of the float one."""
    pf, _ = _run(_session(_float_graph()), camera)
    pq, _ = _run(_session(int8_graph), camera)
    assert pf.max() > 0.55
    assert abs(float(pq.max()) - float(pf.max())) <= 0.02, (pq.max(), pf.max())


def test_fused_session_matches_the_unoptimised_graph(int8_graph, kitti_frame, camera):
    """(b) onnxruntime's fused session against the same graph at ORT_DISABLE_ALL (the
    quantiser's own meaning, CPU-independent). The fused QLinear ops round their requantised
    intermediates differently: measured max |ΔP| 0.003, |ΔU| 0.021 here. Before #33 the
    load-time 8-bit re-quantisation of the U logit conv put U 0.14–0.17 off."""
    import onnxruntime as ort

    fused = _session(int8_graph)
    plain = _session(int8_graph, ort.GraphOptimizationLevel.ORT_DISABLE_ALL)
    for img in (kitti_frame, camera):
        (pa, ua), (pb, ub) = _run(fused, img), _run(plain, img)
        assert np.abs(pa - pb).max() <= 0.01, (np.abs(pa - pb).max(), isa_summary())
        assert np.abs(ua - ub).max() <= 0.05, (np.abs(ua - ub).max(), isa_summary())


def test_optimised_session_holds_only_seven_bit_convolutions(int8_graph, tmp_path):
    """(a) The graph onnxruntime actually runs (its optimised form, written by the session):
    every QLinearConv has symmetric weights with |w| ≤ WEIGHT_RANGE — exact u8×s8 pair sums on
    AVX2 — and the two one-channel logit convolutions are float, so are P and U."""
    onnx = pytest.importorskip("onnx")
    import onnxruntime as ort
    from onnx import numpy_helper

    from pixer_cv.runtime.quantize import WEIGHT_RANGE

    opts = ort.SessionOptions()
    opts.optimized_model_filepath = str(tmp_path / "optimised.onnx")
    ort.InferenceSession(str(int8_graph), opts, providers=["CPUExecutionProvider"])
    model = onnx.load(str(tmp_path / "optimised.onnx"))
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    qconvs = [n for n in model.graph.node if n.op_type == "QLinearConv"]
    assert len(qconvs) == 8
    for node in qconvs:
        w, w_zero = init[node.input[3]], init[node.input[5]]
        assert w.dtype == np.int8 and not np.any(w_zero), node.name
        assert int(np.abs(w.astype(np.int32)).max()) <= WEIGHT_RANGE, node.name
        assert w.shape[0] > 1, f"a one-channel logit conv was quantised: {node.name}"
    float_convs = [n for n in model.graph.node if n.op_type == "Conv"]
    assert len(float_convs) == 2
    assert {o.name: o.type.tensor_type.elem_type for o in model.graph.output} == {
        "prob": onnx.TensorProto.FLOAT, "uncertainty": onnx.TensorProto.FLOAT}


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
    graph = onnx.load_from_string(data).graph
    producer = {o: n.op_type for n in graph.node for o in n.output}
    assert {producer[o.name] for o in graph.output} == {"Sigmoid"}  # the tail is float (issue #33)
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
