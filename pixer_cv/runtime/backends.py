"""Inference backends: run the network on a (B, 1, H, W) float32 batch → (P, U) numpy maps.

A backend is built from a :class:`ModelSource` (the torch network, an ONNX graph, or both) and
called on padded batches. ``torch`` needs PyTorch; ``onnxruntime`` and ``cv2.dnn`` run from
the ONNX graph alone, so a :class:`~pixer_cv.Pixer` loaded from an ``.onnx`` file (e.g. the
shipped default) never imports torch. ``onnxruntime-int8`` runs the statically quantised graph
(:mod:`pixer_cv.runtime.quantize`; shipped for the default weights). ``auto`` picks
``onnxruntime`` when it is installed, else ``torch``; ``Pixer.from_pretrained``'s ``auto``
prefers the shipped int8 graph (fastest here, see docs/performance.md).
"""
from __future__ import annotations

import importlib.util
import threading
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from ..registry import Registry
from ..model.fold import fold_batchnorm
from .threads import num_threads

BACKENDS: Registry[Callable[..., Any]] = Registry("backend")

MAP_OUTPUTS = ("prob", "uncertainty", "utility")
"""The network's map outputs, in the order backends return them (``utility`` only when the
weights have a utility head, issue #27)."""


def require_torch():
    try:
        import torch
    except ImportError as exc:  # torch-free install
        raise ImportError(
            "this needs PyTorch (pip install torch); inference alone runs without it: load the "
            "model from ONNX (Pixer.from_onnx / Pixer.from_pretrained(backend='onnxruntime'))"
        ) from exc
    return torch


def resolve_backend(name: str) -> str:
    """``"auto"`` → ``"onnxruntime"`` if importable, else ``"torch"``; other names unchanged."""
    if name == "auto":
        return "onnxruntime" if importlib.util.find_spec("onnxruntime") is not None else "torch"
    return name


class ModelSource:
    """The network a backend runs: a torch ``PixerNet``, serialised ONNX bytes, or both.

    Args:
        net: a ``PixerNet`` (eval mode) or None.
        onnx: ONNX bytes with dynamic (B, H, W) (as written by ``export_onnx``) or None.
        net_factory: called (once) to build ``net`` lazily when only ONNX was given but a
            torch network is asked for (e.g. the shipped ``.pt`` next to the ``.onnx``).
        int8: the statically quantised graph (:mod:`pixer_cv.runtime.quantize`) or None.
    """

    def __init__(self, net: Any = None, onnx: Optional[bytes] = None,
                 net_factory: Optional[Callable[[], Any]] = None,
                 int8: Optional[bytes] = None) -> None:
        if net is None and onnx is None and net_factory is None and int8 is None:
            raise ValueError("ModelSource needs a torch network, ONNX bytes, or a factory")
        self._net = net
        self._onnx = onnx
        self._int8 = int8
        self._factory = net_factory
        self._lock = threading.Lock()

    @property
    def has_net(self) -> bool:
        return self._net is not None or self._factory is not None

    def network(self) -> Any:
        """The torch ``PixerNet`` (built on first call when a factory was given)."""
        with self._lock:
            if self._net is None:
                if self._factory is None:
                    raise ValueError(
                        "this model was loaded from ONNX only; the torch network (and "
                        "backend='torch', training, the SiLK adapter) needs the .pt weights"
                    )
                self._net = self._factory()
            return self._net

    def int8_bytes(self) -> bytes:
        """The int8 graph; int8 needs calibration images, so it is never made implicitly."""
        if self._int8 is None:
            raise ValueError(
                "backend='onnxruntime-int8' needs a quantised graph: the shipped weights carry "
                "one (Pixer.from_pretrained); for other weights run `pixer-cv export --onnx "
                "OUT.onnx --int8 --calib IMAGE_DIR` and load OUT.onnx with Pixer.from_onnx")
        return self._int8

    def onnx_bytes(self) -> bytes:
        """Dynamic-shape ONNX graph (exported from the torch network when not given)."""
        with self._lock:
            if self._onnx is None:
                from .onnx import export_onnx

                net = self._net if self._net is not None else self._factory()  # type: ignore[misc]
                self._net = net
                self._onnx = export_onnx(net)
            return self._onnx


@BACKENDS.register("torch")
class TorchBackend:
    """PyTorch eager inference (``inference_mode``, BatchNorm folded).

    Args:
        channels_last: run in ``torch.channels_last`` memory format (measured slower than
            NCHW for the ``lite`` net on this 2-core CPU, hence off by default).
        dtype: ``"float32"`` or ``"bfloat16"`` (CPU autocast; outputs are returned as float32;
            its error against float32 is measured by ``benchmarks/backend_accuracy.py``, in
            ``benchmarks/BACKENDS.md``).
    """

    def __init__(self, source: ModelSource, device: str = "cpu", *, channels_last: bool = False,
                 dtype: str = "float32") -> None:
        torch = require_torch()
        if dtype not in ("float32", "bfloat16"):
            raise ValueError(f"dtype must be 'float32' or 'bfloat16', got {dtype!r}")
        self.device = torch.device(device)
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.dtype = dtype
        self.model = fold_batchnorm(source.network()).to(self.device)
        if channels_last:
            self.model = self.model.to(memory_format=torch.channels_last)

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """batch: (B, 1, H, W) float32 → P, U: (B, h, w) float32 in [0, 1]."""
        import torch

        with torch.inference_mode():
            x = torch.from_numpy(batch).to(self.device).contiguous(memory_format=self.memory_format)
            if self.dtype == "bfloat16":
                with torch.autocast(self.device.type, dtype=torch.bfloat16):
                    maps = self.model.predict(x)
            else:
                maps = self.model.predict(x)
        return tuple(m[:, 0].float().cpu().numpy() for m in maps)


BACKENDS.register("torch-channels-last",
                  lambda source, device="cpu": TorchBackend(source, device, channels_last=True))
BACKENDS.register("torch-bf16",
                  lambda source, device="cpu": TorchBackend(source, device, dtype="bfloat16"))


@BACKENDS.register("onnxruntime")
class OnnxRuntimeBackend:
    """onnxruntime CPU inference of the ONNX graph (dynamic shapes; no torch needed).

    Threads: ``intra_op_num_threads`` = :func:`pixer_cv.runtime.threads.num_threads`.
    ``int8=True`` runs the source's quantised graph (backend ``onnxruntime-int8``).
    """

    def __init__(self, source: ModelSource, device: str = "cpu", *, int8: bool = False) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ImportError("backend='onnxruntime' needs: pip install 'pixer_cv[onnx]'") from exc
        if device != "cpu":
            raise ValueError(f"backend='onnxruntime' runs on the CPU here, got device={device!r}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = num_threads()
        opts.inter_op_num_threads = 1
        # no busy-waiting after a run: spinning threads would steal the cores from the
        # detector and the pre/post-processing that run right after (measured: 10x slower
        # resizes, and no gain from running the network concurrently with the detector)
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        graph = source.int8_bytes() if int8 else source.onnx_bytes()
        self.session = ort.InferenceSession(graph, opts,
                                            providers=["CPUExecutionProvider"])
        names = {o.name for o in self.session.get_outputs()}
        self.outputs = [n for n in MAP_OUTPUTS if n in names]

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, ...]:
        maps = self.session.run(self.outputs, {"image": np.ascontiguousarray(batch)})
        return tuple(m[:, 0] for m in maps)


BACKENDS.register("onnxruntime-int8",
                  lambda source, device="cpu": OnnxRuntimeBackend(source, device, int8=True))


@BACKENDS.register("cv2.dnn")
class OpenCVDnnBackend:
    """OpenCV DNN inference of the ONNX graph (no torch needed); one net per input size,
    run under a lock (a cv2.dnn net is not re-entrant)."""

    def __init__(self, source: ModelSource, device: str = "cpu") -> None:
        if device != "cpu":
            raise ValueError(f"backend='cv2.dnn' runs on the CPU here, got device={device!r}")
        self.source = source
        self.nets: Dict[tuple, Any] = {}
        self.lock = threading.Lock()

    def __call__(self, batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        import cv2

        key = batch.shape[1:]
        with self.lock:
            if key not in self.nets:  # the graph is read (and checked) once per input size
                if b"utility_head" in self.source.onnx_bytes():
                    raise ValueError("backend='cv2.dnn' cannot run a graph with a utility head (OpenCV's "
                                     "importer lacks CumSum): use backend='onnxruntime' or 'torch'")
                data = np.frombuffer(self.source.onnx_bytes(), np.uint8)
                self.nets[key] = cv2.dnn.readNetFromONNX(data)
            net = self.nets[key]
            names = list(MAP_OUTPUTS[:2])
            out = []
            for item in batch:
                net.setInput(np.ascontiguousarray(item[None]))
                out.append([m[0, 0] for m in net.forward(names)])
        return tuple(np.stack([o[k] for o in out]) for k in range(len(names)))
