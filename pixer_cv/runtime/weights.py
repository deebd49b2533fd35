"""Weight files: format, safe loading (no code execution) and the shipped-weights manifest.

A weight file is a ``torch.save`` of a plain dict::

    {"format": "pixer_cv.weights/1", "preset": "lite", "state_dict": {...}, "meta": {...}}

It is read with ``torch.load(..., weights_only=True)``, which refuses pickled code, so a
user-supplied file cannot execute anything when loaded.
"""
from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

FORMAT = "pixer_cv.weights/1"
PathLike = Union[str, Path]


def sha256_of(path: PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def safe_torch_load(path: PathLike, what: str = "weights") -> Any:
    """``torch.load`` with ``weights_only=True`` and errors that name the file."""
    from .backends import require_torch

    torch = require_torch()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} file not found: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated, corrupt, or contains forbidden (code) objects
        raise ValueError(
            f"could not read {what} file {path}: it is truncated, corrupt, or not a "
            f"pixer_cv/PyTorch tensor file that loads without executing code ({exc.__class__.__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''})"
        ) from None


def save_weights(path: PathLike, preset: str, state_dict: Mapping[str, Any],
                 meta: Optional[Dict[str, Any]] = None) -> Path:
    """Write an inference weight file atomically (temp file + rename; a Ctrl-C waits for it:
    :func:`pixer_cv.eval.report.write_bytes_atomic`)."""
    import io

    import torch

    from ..eval.report import write_bytes_atomic

    payload = {"format": FORMAT, "preset": preset,
               "state_dict": {k: v.detach().cpu().contiguous() for k, v in state_dict.items()},
               "meta": dict(meta or {})}
    buf = io.BytesIO()
    torch.save(payload, buf)
    return write_bytes_atomic(path, buf.getvalue())


def read_weights(path: PathLike) -> Dict[str, Any]:
    """Read and validate a weight file; returns the payload dict (see module docstring)."""
    payload = safe_torch_load(path, "weights")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(
            f"{path} is not a pixer_cv weight file (expected a dict with format={FORMAT!r}); "
            "training checkpoints can be converted with `pixer-cv export`"
        )
    if not isinstance(payload.get("state_dict"), dict) or not isinstance(payload.get("preset"), str):
        raise ValueError(f"{path}: weight file lacks 'preset' or 'state_dict'")
    return payload


def _weights_dir():
    return resources.files("pixer_cv.weights")


def manifest() -> Dict[str, Dict[str, Any]]:
    """The shipped-weights manifest: name → {"file", "preset", "sha256", ...}."""
    entry = _weights_dir() / "manifest.json"
    if not entry.is_file():
        return {}
    return json.loads(entry.read_text())


def pretrained_path(name: str = "default", kind: str = "pt") -> tuple[Path, Dict[str, Any]]:
    """Path of shipped weights ``name`` after checking its sha256 against the manifest.

    Args:
        name: manifest entry.
        kind: ``"pt"`` (torch weight file), ``"onnx"`` (the same network as an ONNX graph,
            for torch-free inference) or ``"int8"`` (that graph statically quantised);
            ``FileNotFoundError`` when the entry ships none.
    """
    entries = manifest()
    if name not in entries:
        available = ", ".join(sorted(entries)) or "none (no trained weights are shipped in this build)"
        raise ValueError(f"no pretrained PIXER weights named {name!r}; available: {available}")
    if kind not in ("pt", "onnx", "int8"):
        raise ValueError(f"kind must be 'pt', 'onnx' or 'int8', got {kind!r}")
    info = entries[name]
    file_info = info if kind == "pt" else info.get(kind)
    if file_info is None:
        what = "ONNX graph" if kind == "onnx" else "int8 graph"
        raise FileNotFoundError(f"shipped weights {name!r} have no {what} in this build")
    path = Path(str(_weights_dir() / file_info["file"]))
    if not path.is_file():
        raise FileNotFoundError(f"shipped weights {name!r} missing from the package: {path}")
    digest = sha256_of(path)
    if digest != file_info["sha256"]:
        raise ValueError(
            f"shipped weights {path} fail their sha256 check (expected {file_info['sha256']}, "
            f"got {digest}): the installation is corrupt; reinstall pixer_cv"
        )
    return path, info
