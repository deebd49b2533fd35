"""Atomic checkpoints (temp file + fsync + rename) loaded without executing code."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, Dict, Union

import torch

from ..runtime.weights import safe_torch_load

PathLike = Union[str, Path]
CHECKPOINT_FORMAT = "pixer_cv.checkpoint/1"


def save_checkpoint(path: PathLike, state: Dict[str, Any]) -> Path:
    """Write ``state`` to ``path`` atomically: a kill mid-save never corrupts ``path``."""
    from ..eval.report import signals_deferred

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with signals_deferred():  # a second Ctrl-C waits: no temporary file left behind
        try:
            with open(tmp, "wb") as f:
                torch.save({"format": CHECKPOINT_FORMAT, **state}, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    return path


def load_checkpoint(path: PathLike) -> Dict[str, Any]:
    """Read a checkpoint (``weights_only``); clear errors for missing/corrupt/foreign files."""
    state = safe_torch_load(path, "checkpoint")
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a pixer_cv training checkpoint ({CHECKPOINT_FORMAT})")
    return state


def git_commit() -> str:
    """Commit of the source tree this package runs from, or "unknown"."""
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except Exception:
        return "unknown"


def write_json(path: PathLike, obj: Any) -> None:
    from ..eval.report import write_text_atomic

    write_text_atomic(path, json.dumps(obj, indent=2, default=str))
