"""Thread count for inference, without importing torch when it is not already loaded."""
from __future__ import annotations

import os
import sys

_override: list = []


def set_threads(n: int) -> None:
    """Threads for pixer_cv inference: ``torch.set_num_threads`` if torch is loaded, and the
    intra-op count of onnxruntime sessions created afterwards."""
    n = int(n)
    if n < 1:
        raise ValueError(f"thread count must be >= 1, got {n}")
    _override[:] = [n]
    if sys.modules.get("torch") is not None:
        sys.modules["torch"].set_num_threads(n)


def num_threads() -> int:
    """The count set by :func:`set_threads`, else torch's (when loaded), else ``OMP_NUM_THREADS``
    or the CPU count."""
    if _override:
        return _override[0]
    torch = sys.modules.get("torch")
    if torch is not None:
        return int(torch.get_num_threads())
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
