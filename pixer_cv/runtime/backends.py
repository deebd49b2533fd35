"""Inference backends: run the network on a (B, 1, H, W) float32 batch → (P, U) numpy maps."""
from __future__ import annotations

import copy
from typing import Callable, Tuple

import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from ..model import PixerNet
from ..registry import Registry

BACKENDS: Registry[Callable[..., "TorchBackend"]] = Registry("backend")


def fold_batchnorm(model: nn.Module) -> nn.Module:
    """Copy of ``model`` (eval mode) with every Conv2d→BatchNorm2d pair folded into one conv."""
    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            children = list(module.children())
            for i in range(len(children) - 1):
                conv, bn = children[i], children[i + 1]
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    module[i] = fuse_conv_bn_eval(conv, bn)
                    module[i + 1] = nn.Identity()
    return model


@BACKENDS.register("torch")
class TorchBackend:
    """PyTorch eager inference (``inference_mode``, BatchNorm folded)."""

    def __init__(self, model: PixerNet, device: str = "cpu") -> None:
        self.device = torch.device(device)
        self.model = fold_batchnorm(model).to(self.device)

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """batch: (B, 1, H, W) float32 → P, U: (B, h, w) float32 in [0, 1]."""
        with torch.inference_mode():
            x = torch.from_numpy(batch).to(self.device)
            prob, unc = self.model.predict(x)
        return prob[:, 0].float().cpu().numpy(), unc[:, 0].float().cpu().numpy()


@BACKENDS.register("onnxruntime")
class OnnxRuntimeBackend:
    """onnxruntime CPU inference of the exported network (dynamic shapes).

    Threads: ``intra_op_num_threads`` = ``torch.get_num_threads()`` at construction.
    """

    def __init__(self, model: PixerNet, device: str = "cpu") -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ImportError("backend='onnxruntime' needs: pip install 'pixer_cv[onnx]'") from exc
        from .onnx import export_onnx

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = torch.get_num_threads()
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(export_onnx(model), opts, providers=["CPUExecutionProvider"])

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        prob, unc = self.session.run(["prob", "uncertainty"], {"image": np.ascontiguousarray(batch)})
        return prob[:, 0], unc[:, 0]


@BACKENDS.register("cv2.dnn")
class OpenCVDnnBackend:
    """OpenCV DNN inference; cv2.dnn needs static shapes, so one net is exported per input size."""

    def __init__(self, model: PixerNet, device: str = "cpu") -> None:
        import threading

        self.model = model
        self.nets: dict = {}
        self.lock = threading.Lock()

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        import cv2

        from .onnx import export_onnx

        key = batch.shape
        with self.lock:
            if key not in self.nets:
                data = export_onnx(self.model, height=key[2], width=key[3])
                self.nets[key] = cv2.dnn.readNetFromONNX(np.frombuffer(data, np.uint8))
            net = self.nets[key]
            out = []
            for item in batch:  # exported with batch 1
                net.setInput(np.ascontiguousarray(item[None]))
                prob, unc = net.forward(["prob", "uncertainty"])
                out.append((prob[0, 0], unc[0, 0]))
        return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])
