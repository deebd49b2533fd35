"""PIXER networks: tensors in, tensors out (no cv2, no I/O).

``PRESETS``/``PresetConfig`` (:mod:`.presets`) are plain data and import without PyTorch, so
the torch-free ONNX runtime can read a preset's stride and padding; the networks need torch and
are imported on first use.
"""
from __future__ import annotations

from importlib import import_module
from typing import Any

from .presets import PRESETS, PresetConfig

_LAZY = {
    "PixerNet": ".network",
    "PixerOutput": ".network",
    "build_model": ".network",
    "count_conv_flops": ".flops",
}

__all__ = ["PixerNet", "PixerOutput", "PRESETS", "PresetConfig", "build_model", "count_conv_flops"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
