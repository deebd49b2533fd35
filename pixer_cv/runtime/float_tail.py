"""Keep the tail of a QDQ int8 graph in float: the logit convolutions, what follows them, and
the graph outputs (issue #33).

onnxruntime's static quantiser excludes the named logit convolutions, but it still wraps their
outputs, the sigmoids and the graph outputs in QuantizeLinear → DequantizeLinear pairs. At
session load onnxruntime then rebuilds each excluded convolution as a ``QLinearConv`` with
8-bit per-tensor weights (``WeightBiasQuantization``): |w| up to 128, which AVX2's saturating
u8×s8 pair sums cannot hold, and u8 outputs that clip P and U. :func:`keep_tail_float` removes
those pairs so the session holds only the 7-bit convolutions the quantiser made.

The tail is found on the graph, not by name: starting at ``float_nodes`` it follows consumers
(looking through Q → DQ pairs) that either have one dynamic input (a sigmoid) or lead to no
quantised convolution (a convolution whose weight is a DequantizeLinear output). A Q → DQ pair
on a tail tensor is removed for its tail consumers and for graph outputs; a consumer outside
the tail (the concatenation of P with the features, which feeds a quantised convolution)
keeps its quantised copy.
"""
from __future__ import annotations

from collections import defaultdict
from typing import Any, Dict, Iterable, List, Set

QDQ = ("QuantizeLinear", "DequantizeLinear")


class _Graph:
    """Producer / consumer index of an ONNX graph's nodes."""

    def __init__(self, graph: Any) -> None:
        self.nodes: List[Any] = list(graph.node)
        self.initializers = {t.name for t in graph.initializer}
        self.outputs = {o.name for o in graph.output}
        self.producer: Dict[str, Any] = {o: n for n in self.nodes for o in n.output}
        self.consumers: Dict[str, List[Any]] = defaultdict(list)
        for n in self.nodes:
            for name in n.input:
                self.consumers[name].append(n)
        self._reaches: Dict[str, bool] = {}

    def is_quantised_conv(self, node: Any) -> bool:
        weight = self.producer.get(node.input[1]) if len(node.input) > 1 else None
        return node.op_type == "Conv" and weight is not None and weight.op_type == "DequantizeLinear"

    def reaches_quantised_conv(self, node: Any) -> bool:
        """Whether ``node`` is, or leads to, a quantised convolution."""
        if node.name not in self._reaches:
            self._reaches[node.name] = False  # a DAG: no cycle can read this placeholder
            self._reaches[node.name] = self.is_quantised_conv(node) or any(
                self.reaches_quantised_conv(c) for o in node.output for c in self.consumers[o])
        return self._reaches[node.name]

    def users(self, tensor: str) -> List[Any]:
        """Consumers of ``tensor``, looking through Q → DQ pairs."""
        out: List[Any] = []
        for c in self.consumers[tensor]:
            if c.op_type == "QuantizeLinear":
                for dq in self.consumers[c.output[0]]:
                    out.extend(self.consumers[dq.output[0]])
            else:
                out.append(c)
        return out

    def dynamic_inputs(self, node: Any) -> List[str]:
        return [i for i in node.input if i and i not in self.initializers]


def tail_nodes(graph: Any, float_nodes: Iterable[str]) -> Set[str]:
    """Names of the nodes that must compute in float: ``float_nodes`` (present in the graph)
    and every consumer reached from them that has one dynamic input or leads to no quantised
    convolution. Q/DQ nodes are never in the tail."""
    g = graph if isinstance(graph, _Graph) else _Graph(graph)
    seeds = set(float_nodes)
    stack = [n for n in g.nodes if n.name in seeds]
    tail: Set[str] = set()
    while stack:
        node = stack.pop()
        if node.name in tail:
            continue
        tail.add(node.name)
        for out in node.output:
            for c in g.users(out):
                if c.op_type in QDQ:
                    continue
                if len(g.dynamic_inputs(c)) == 1 or not g.reaches_quantised_conv(c):
                    stack.append(c)
    return tail


def keep_tail_float(model: Any, float_nodes: Iterable[str]) -> Set[str]:
    """Remove, in place, the Q → DQ pairs on the tail's tensors of ``model`` (an
    ``onnx.ModelProto`` in QDQ form), and the initializers only they read; returns the names
    of the removed nodes.

    A graph output keeps its name and becomes the float tensor; a consumer outside the tail
    still reads a DequantizeLinear (renamed ``<output>_quantised`` when it was a graph output).
    """
    g = _Graph(model.graph)
    tail = tail_nodes(g, float_nodes)
    removed: Set[str] = set()
    rename: Dict[str, str] = {}
    for q in g.nodes:
        src = g.producer.get(q.input[0]) if q.op_type == "QuantizeLinear" else None
        if src is None or src.name not in tail:
            continue
        tensor = q.input[0]
        still_used = False
        for dq in list(g.consumers[q.output[0]]):
            deq = dq.output[0]
            outside = [c for c in g.consumers[deq] if c.name not in tail]
            for c in g.consumers[deq]:
                if c.name in tail:
                    _replace_input(c, deq, tensor)
            if deq in g.outputs:
                rename[tensor] = deq
                if outside:
                    dq.output[0] = deq + "_quantised"
                    for c in outside:
                        _replace_input(c, deq, dq.output[0])
            if outside:
                still_used = True
            else:
                removed.add(dq.name)
        if not still_used:
            removed.add(q.name)
    kept = [n for n in g.nodes if n.name not in removed]
    for n in kept:
        n.input[:] = [rename.get(i, i) for i in n.input]
        n.output[:] = [rename.get(o, o) for o in n.output]
    del model.graph.node[:]
    model.graph.node.extend(kept)
    used = {name for n in kept for name in n.input}
    unused = [t for t in model.graph.initializer if t.name not in used]
    for t in unused:  # the removed pairs' scales and zero points
        model.graph.initializer.remove(t)
    return removed


def _replace_input(node: Any, old: str, new: str) -> None:
    node.input[:] = [new if i == old else i for i in node.input]
