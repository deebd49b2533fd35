"""keep_tail_float on a hand-made QDQ graph: which nodes go, what the outputs become, and the
numbers (1×1 convolutions on a 1×1 image, worked out by hand)."""
from __future__ import annotations

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402

from pixer_cv.runtime.float_tail import keep_tail_float, tail_nodes  # noqa: E402


def _graph() -> "onnx.ModelProto":
    """x → Q/DQ → conv_a (int8 weights 2, 4 as two channels) → Q/DQ → logit (float weights
    0.5, 0.25) → Q/DQ → sigmoid → Q/DQ → prob; DQ(prob) ⊕ DQ(x) → concat → Q/DQ → conv_b
    (int8 weights) → u. Activation scale 1/16, zero point 0 (u8)."""
    init = [
        numpy_helper.from_array(np.array(1 / 16, np.float32), "s"),
        numpy_helper.from_array(np.array(0, np.uint8), "z"),
        numpy_helper.from_array(np.array([2, 4], np.int8).reshape(2, 1, 1, 1), "wa_q"),
        numpy_helper.from_array(np.array([1.0, 1.0], np.float32), "wa_s"),
        numpy_helper.from_array(np.array([0, 0], np.int8), "wa_z"),
        numpy_helper.from_array(np.array([0.5, 0.25], np.float32).reshape(1, 2, 1, 1), "wl"),
        numpy_helper.from_array(np.array([1, 1], np.int8).reshape(1, 2, 1, 1), "wb_q"),
        numpy_helper.from_array(np.array([1.0], np.float32), "wb_s"),
        numpy_helper.from_array(np.array([0], np.int8), "wb_z"),
    ]
    n = helper.make_node
    nodes = [
        n("QuantizeLinear", ["x", "s", "z"], ["x_q"], name="x_Q"),
        n("DequantizeLinear", ["x_q", "s", "z"], ["x_dq"], name="x_DQ"),
        n("DequantizeLinear", ["wa_q", "wa_s", "wa_z"], ["wa"], name="wa_DQ", axis=0),
        n("Conv", ["x_dq", "wa"], ["a"], name="conv_a"),
        n("QuantizeLinear", ["a", "s", "z"], ["a_q"], name="a_Q"),
        n("DequantizeLinear", ["a_q", "s", "z"], ["a_dq"], name="a_DQ"),
        n("Conv", ["a_dq", "wl"], ["l"], name="logit"),
        n("QuantizeLinear", ["l", "s", "z"], ["l_q"], name="l_Q"),
        n("DequantizeLinear", ["l_q", "s", "z"], ["l_dq"], name="l_DQ"),
        n("Sigmoid", ["l_dq"], ["p"], name="sigmoid"),
        n("QuantizeLinear", ["p", "s", "z"], ["p_q"], name="p_Q"),
        n("DequantizeLinear", ["p_q", "s", "z"], ["prob"], name="p_DQ"),
        n("Concat", ["prob", "x_dq"], ["c"], name="concat", axis=1),
        n("QuantizeLinear", ["c", "s", "z"], ["c_q"], name="c_Q"),
        n("DequantizeLinear", ["c_q", "s", "z"], ["c_dq"], name="c_DQ"),
        n("DequantizeLinear", ["wb_q", "wb_s", "wb_z"], ["wb"], name="wb_DQ", axis=0),
        n("Conv", ["c_dq", "wb"], ["u"], name="conv_b"),
    ]
    graph = helper.make_graph(
        nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1, 1, 1])],
        [helper.make_tensor_value_info("prob", TensorProto.FLOAT, [1, 1, 1, 1]),
         helper.make_tensor_value_info("u", TensorProto.FLOAT, [1, 1, 1, 1])], init)
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])


def _run(model, x):
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    sess = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
    return sess.run(["prob", "u"], {"x": np.full((1, 1, 1, 1), x, np.float32)})


def test_tail_is_the_logit_and_its_sigmoid_not_the_concat():
    assert tail_nodes(_graph().graph, ["logit"]) == {"logit", "sigmoid"}
    assert tail_nodes(_graph().graph, ["absent"]) == set()


def test_removed_pairs_and_renamed_outputs():
    model = _graph()
    removed = keep_tail_float(model, ["logit"])
    assert removed == {"l_Q", "l_DQ"}  # the sigmoid's Q stays for the concat's copy
    onnx.checker.check_model(model)
    by_name = {n.name: n for n in model.graph.node}
    assert list(by_name["sigmoid"].input) == ["l"] and list(by_name["sigmoid"].output) == ["prob"]
    assert list(by_name["p_Q"].input) == ["prob", "s", "z"]
    assert list(by_name["p_DQ"].output) == ["prob_quantised"]
    assert list(by_name["concat"].input) == ["prob_quantised", "x_dq"]
    assert list(by_name["logit"].input) == ["a_dq", "wl"]  # its input stays quantised


def test_numbers_by_hand():
    """x = 0.5: a = (1.0, 2.0) exactly on the 1/16 grid; logit = 0.5·1 + 0.25·2 = 1.0,
    P = sigmoid(1) = 0.7310586. Before: P on the 1/16 grid = 12/16 = 0.75 (0.7310586·16 =
    11.697 → 12). u = P_q + x: 0.75 + 0.5 = 1.25 in both graphs (the concat still reads P
    quantised)."""
    before = _run(_graph(), 0.5)
    model = _graph()
    keep_tail_float(model, ["logit"])
    after = _run(model, 0.5)
    assert before[0].item() == 0.75
    assert after[0].item() == pytest.approx(1 / (1 + np.exp(-1.0)), abs=1e-7)
    assert before[1].item() == after[1].item() == 1.25


def test_an_absent_optional_input_is_not_a_dynamic_input():
    """Clip(p, "", max) after the sigmoid: ONNX writes an absent optional input as "". The
    clip has one dynamic input, so it stays in the float tail like the sigmoid; counting "" as
    a second input would put it back into the quantised part (it leads to conv_b)."""
    from pixer_cv.runtime.float_tail import _Graph

    model = _graph()
    g = model.graph
    g.initializer.append(numpy_helper.from_array(np.array(0.9, np.float32), "clip_max"))
    k = [i for i, n in enumerate(g.node) if n.name == "sigmoid"][0]
    g.node[k].output[0] = "p_raw"
    g.node.insert(k + 1, helper.make_node("Clip", ["p_raw", "", "clip_max"], ["p"], name="clip"))
    assert _Graph(g).dynamic_inputs(g.node[k + 1]) == ["p_raw"]
    assert tail_nodes(g, ["logit"]) == {"logit", "sigmoid", "clip"}
