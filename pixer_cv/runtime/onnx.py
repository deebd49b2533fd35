"""ONNX export of the inference network (BatchNorm folded): image (B, 1, H, W) → prob, uncertainty
(B, 1, h, w) at the network's output resolution (the runtime upsamples)."""
from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Optional, Union

import torch
from torch import nn

from ..model import PixerNet
from ..model.fold import fold_batchnorm


def _with_metadata(data: bytes, props: dict) -> bytes:
    """Add ``metadata_props`` (read back by onnxruntime) when the ``onnx`` package is installed."""
    try:
        import onnx
    except ImportError:
        return data
    model = onnx.load_from_string(data)
    for key, value in props.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    return model.SerializeToString()


class _Predict(nn.Module):
    def __init__(self, net: PixerNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, image: torch.Tensor):
        return self.net.predict(image)


def export_onnx(net: PixerNet, out: Union[str, Path, io.BytesIO, None] = None, *,
                height: Optional[int] = None, width: Optional[int] = None, opset: int = 17) -> bytes:
    """Export ``net`` to ONNX; dynamic (B, H, W) unless ``height``/``width`` fix them.

    H and W must be multiples of the preset's ``pad_multiple`` at run time. Returns the bytes
    (and writes them to ``out`` when given).
    """
    module = _Predict(fold_batchnorm(net)).eval()
    m = max(net.config.pad_multiple, net.config.stride, 1)
    # the trace input must survive the network's valid convolutions (silk-vgg4 shrinks by 2 × border)
    grow = -(-2 * int(getattr(net.config, "border", 0)) // m) * m
    dummy = torch.zeros(1, 1, height or 8 * m + grow, width or 12 * m + grow)
    outputs = ["prob", "uncertainty"] + (["utility"] if getattr(net, "utility_head", None) is not None else [])
    dynamic = None if (height and width) else {"image": {0: "batch", 2: "height", 3: "width"},
                                                **{o: {0: "batch", 2: "h", 3: "w"} for o in outputs}}
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, (dummy,), buf, input_names=["image"],
                          output_names=outputs, dynamic_axes=dynamic,
                          opset_version=opset, dynamo=False)
    data = _with_metadata(buf.getvalue(), {"pixer_cv.preset": net.config.name,
                                           "pixer_cv.stride": str(net.config.stride)})
    if isinstance(out, io.BytesIO):
        out.write(data)
    elif out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_bytes(data)
    return data
