"""Static int8 quantisation of the inference graph (onnxruntime QDQ, per-channel weights).

The ``lite`` network is a stack of 3×3 convolutions, which onnxruntime runs in int8 with VNNI /
AMX where the CPU has them (about 1.3× faster than float32 here at 1241×376, see docs/performance.md's
performance table). Activation ranges are calibrated (min–max) on a few real grey images run
through the same padding as inference. The one-channel logit convolutions, the sigmoids after
them and the graph outputs stay float (:mod:`pixer_cv.runtime.float_tail`): P, U and utility are
not clipped to a u8 range, and onnxruntime finds no excluded convolution to re-quantise with
8-bit weights at load, so the session holds only 7-bit ``QLinearConv``s (:data:`WEIGHT_RANGE`). The error against the float graph is measured by
``benchmarks/backend_accuracy.py`` and bounded in ``tests/runtime/test_quantize.py``.

Needs the ``onnx`` package and onnxruntime's quantisation tools (``pip install 'pixer_cv[onnx]'``);
running an already quantised graph needs onnxruntime only.
"""
from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import List, Optional, Union

import cv2
import numpy as np

from ..data.images import IMAGE_SUFFIXES
from ..model.presets import PRESETS
from .float_tail import keep_tail_float
from .preprocess import pad_for_network, to_grey_float

CALIBRATION_SIZE = (480, 640)
"""(H, W) calibration images are resized to (a multiple of every preset's ``pad_multiple``)."""

FLOAT_NODES = ("/keypoint_head/keypoint_head.2/Conv", "/uncertainty_head/uncertainty_head.4/Conv",
               "/utility_head/mlp/mlp.4/Conv", "/utility_head/position/Conv")
"""Graph nodes left in float32: the one-channel logit convolutions of the heads and the
utility head's position table (issue #28: its values are logits, read as they are)."""

WEIGHT_RANGE = 64
"""|int8 weight| ≤ this in a graph :func:`quantize_onnx` writes (``reduce_range``: 7-bit
weights). Without VNNI, x86 CPUs multiply u8 activations by s8 weights with ``vpmaddubsw``,
which adds two products into a saturating int16: 2 · 255 · 127 = 64 770 overflows it, while
2 · 255 · 64 = 32 640 ≤ 32 767 does not. So a 7-bit graph computes the same integers on CPUs
with and without VNNI (measured before the change: up to 0.112 error in P on an AVX2-only
AMD EPYC)."""


def calibration_images(folder: Union[str, Path], count: int = 40) -> List[np.ndarray]:
    """Up to ``count`` grey uint8 images from ``folder``, evenly spaced over its sorted files.

    Raises:
        FileNotFoundError: the folder does not exist or holds no readable image.
        ValueError: ``count`` < 1.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    root = Path(folder)
    if not root.is_dir():
        raise FileNotFoundError(f"calibration folder not found: {root}")
    files = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    step = max(1, len(files) // count)
    out = []
    for path in files[::step][:count]:
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is not None:
            out.append(img)
    if not out:
        raise FileNotFoundError(f"no readable images ({', '.join(IMAGE_SUFFIXES)}) in {root}")
    return out


def _quant_tools():
    try:
        import onnx  # noqa: F401
        from onnxruntime import quantization
    except ImportError as exc:
        raise ImportError("int8 quantisation needs onnx and onnxruntime: "
                          "pip install 'pixer_cv[onnx]'") from exc
    return quantization


def quantize_onnx(onnx_model: bytes, images: Sequence[np.ndarray], *, preset: str = "lite",
                  out: Union[str, Path, None] = None,
                  size: Optional[tuple[int, int]] = CALIBRATION_SIZE) -> bytes:
    """Statically quantise a PIXER ONNX graph to int8 (QDQ, per-channel weights).

    Args:
        onnx_model: float graph bytes as written by :func:`pixer_cv.runtime.onnx.export_onnx`.
        images: calibration images (any dtype/layout :func:`to_grey_float` takes), ideally
            real photos like the training data; at least one.
        preset: the preset the graph was exported from (its input padding).
        out: also write the quantised graph here.
        size: (H, W) calibration images are resized to, or None to keep each image's size.

    Returns:
        The int8 graph's bytes; it keeps the ``pixer_cv.*`` metadata and adds
        ``pixer_cv.quantized = "int8"``.
    """
    quantization = _quant_tools()
    import onnx

    config = PRESETS.get(preset)
    images = list(images)
    if not images:
        raise ValueError("quantize_onnx needs at least one calibration image")
    batches = []
    for i, img in enumerate(images):
        grey = to_grey_float(img, f"images[{i}]")
        if size is not None:
            grey = cv2.resize(grey, (size[1], size[0]), interpolation=cv2.INTER_AREA)
        batches.append({"image": pad_for_network(grey, config)[None, None]})

    class _Reader(quantization.CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(batches)

        def get_next(self):
            return next(self._it, None)

    try:
        source = onnx.load_from_string(onnx_model)
    except Exception as exc:  # not a protobuf graph
        raise ValueError(f"not an ONNX graph: {exc.__class__.__name__}") from None
    meta = {p.key: p.value for p in source.metadata_props}
    present = {n.name for n in source.graph.node}
    with tempfile.TemporaryDirectory() as tmp:
        src, pre, dst = (Path(tmp) / n for n in ("float.onnx", "pre.onnx", "int8.onnx"))
        src.write_bytes(onnx_model)
        quantization.quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        quantization.quantize_static(
            str(pre), str(dst), _Reader(), quant_format=quantization.QuantFormat.QDQ,
            per_channel=True, activation_type=quantization.QuantType.QUInt8,
            weight_type=quantization.QuantType.QInt8, reduce_range=True,
            calibrate_method=quantization.CalibrationMethod.MinMax,
            nodes_to_exclude=[n for n in FLOAT_NODES if n in present])
        model = onnx.load(str(dst))
    keep_tail_float(model, [n for n in FLOAT_NODES if n in present])
    del model.metadata_props[:]
    for key, value in {**meta, "pixer_cv.quantized": "int8"}.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    data = model.SerializeToString()
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_bytes(data)
    return data


def is_quantized(onnx_model: bytes) -> bool:
    """Whether the serialised graph holds DequantizeLinear nodes (as :func:`quantize_onnx`
    writes); a byte search, so it needs neither the ``onnx`` package nor a parse."""
    return b"DequantizeLinear" in onnx_model
