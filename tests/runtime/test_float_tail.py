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


def test_is_quantised_conv_by_hand():
    """conv_a: Conv whose weight comes from a DequantizeLinear → True; logit: Conv with a float
    initializer weight → False; a non-Conv whose second input is dequantised → False; a node
    with one input → False (no second input to look at)."""
    from pixer_cv.runtime.float_tail import _Graph

    model = _graph()
    model.graph.node.append(helper.make_node("Add", ["x_dq", "wa"], ["added"], name="add_dq"))
    g = _Graph(model.graph)
    by = {n.name: n for n in g.nodes}
    assert [g.is_quantised_conv(by[k]) for k in ("conv_a", "conv_b", "logit", "add_dq", "sigmoid")] == \
        [True, True, False, False, False]


def _chain(nodes, outputs):
    inp = [helper.make_tensor_value_info("in", TensorProto.FLOAT, [1])]
    outs = [helper.make_tensor_value_info(o, TensorProto.FLOAT, [1]) for o in outputs]
    return helper.make_graph(nodes, "chain", inp, outs)


def test_the_tail_walk_continues_past_a_node_already_in_it():
    """F → X, Q; X → P, Q (Q reads f and x: two dynamic inputs, leads to no quantised conv).
    Q is reached first (LIFO) and again from X, on top of P: P must still join the tail."""
    n = helper.make_node
    g = _chain([n("Sigmoid", ["in"], ["f"], name="F"), n("Relu", ["f"], ["x"], name="X"),
                n("Neg", ["x"], ["p"], name="P"), n("Add", ["f", "x"], ["q"], name="Q")], ["p", "q"])
    assert tail_nodes(g, ["F"]) == {"F", "X", "P", "Q"}


def test_the_tail_walk_skips_a_quantiser_but_not_the_users_after_it():
    """F's output goes through Q1 → DQ1, whose users are a second quantiser Q2 (skipped: Q/DQ
    are never in the tail) and R (a float user: in the tail)."""
    n = helper.make_node
    g = _chain([n("Sigmoid", ["in"], ["f"], name="F"),
                n("QuantizeLinear", ["f", "s", "z"], ["fq"], name="Q1"),
                n("DequantizeLinear", ["fq", "s", "z"], ["fdq"], name="DQ1"),
                n("QuantizeLinear", ["fdq", "s", "z"], ["fq2"], name="Q2"),
                n("Relu", ["fdq"], ["r"], name="R")], ["fq2", "r"])
    assert tail_nodes(g, ["F"]) == {"F", "R"}


def test_the_whole_rewritten_graph_and_its_dropped_scales():
    """The sigmoid's pair gets scales of its own (sp, zp): the tail keeps P float and drops only
    what nothing reads any more; every other node is pinned (op, inputs, outputs)."""
    model = _graph()
    model.graph.initializer.extend([numpy_helper.from_array(np.array(1 / 16, np.float32), "sl"),
                                    numpy_helper.from_array(np.array(0, np.uint8), "zl")])
    for node in model.graph.node:
        if node.name in ("l_Q", "l_DQ"):
            node.input[1:] = ["sl", "zl"]
    removed = keep_tail_float(model, ["logit"])
    assert removed == {"l_Q", "l_DQ"}
    assert sorted(t.name for t in model.graph.initializer) == sorted(
        ["s", "z", "wa_q", "wa_s", "wa_z", "wl", "wb_q", "wb_s", "wb_z"])
    got = [(n.op_type, list(n.input), list(n.output)) for n in model.graph.node]
    assert got == [
        ("QuantizeLinear", ["x", "s", "z"], ["x_q"]), ("DequantizeLinear", ["x_q", "s", "z"], ["x_dq"]),
        ("DequantizeLinear", ["wa_q", "wa_s", "wa_z"], ["wa"]), ("Conv", ["x_dq", "wa"], ["a"]),
        ("QuantizeLinear", ["a", "s", "z"], ["a_q"]), ("DequantizeLinear", ["a_q", "s", "z"], ["a_dq"]),
        ("Conv", ["a_dq", "wl"], ["l"]), ("Sigmoid", ["l"], ["prob"]),
        ("QuantizeLinear", ["prob", "s", "z"], ["p_q"]), ("DequantizeLinear", ["p_q", "s", "z"], ["prob_quantised"]),
        ("Concat", ["prob_quantised", "x_dq"], ["c"]), ("QuantizeLinear", ["c", "s", "z"], ["c_q"]),
        ("DequantizeLinear", ["c_q", "s", "z"], ["c_dq"]), ("DequantizeLinear", ["wb_q", "wb_s", "wb_z"], ["wb"]),
        ("Conv", ["c_dq", "wb"], ["u"])]
