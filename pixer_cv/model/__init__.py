"""PIXER networks: tensors in, tensors out (no cv2, no I/O)."""
from .network import PixerNet, PixerOutput
from .presets import PRESETS, PresetConfig, build_model
from .flops import count_conv_flops

__all__ = ["PixerNet", "PixerOutput", "PRESETS", "PresetConfig", "build_model", "count_conv_flops"]
