"""Quantise a shipped model's ONNX graph to int8 and record it in the manifest.

    python scripts/quantize_weights.py [--name default] [--calib ../shared/data/train_images]

Calibration uses the training photos only (never an evaluation sequence).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from pixer_cv.runtime.quantize import calibration_images, quantize_onnx
from pixer_cv.runtime.weights import pretrained_path, sha256_of

WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "pixer_cv" / "weights"
DEFAULT_CALIB = Path(__file__).resolve().parents[2] / "shared" / "data" / "train_images"


def quantize_entry(name: str, calib: Path, count: int = 40) -> Path:
    onnx_path, info = pretrained_path(name, kind="onnx")
    target = onnx_path.with_name(onnx_path.stem + ".int8.onnx")
    quantize_onnx(onnx_path.read_bytes(), calibration_images(calib, count), preset=info["preset"],
                  out=target)
    manifest_path = WEIGHTS_DIR / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest[name]["int8"] = {"file": target.name, "sha256": sha256_of(target),
                              "bytes": target.stat().st_size,
                              "calibration": f"{count} images of {calib.name}/ (min-max, QDQ, per-channel)"}
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    return target


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--name", default="default")
    ap.add_argument("--calib", type=Path, default=DEFAULT_CALIB)
    ap.add_argument("--count", type=int, default=40)
    args = ap.parse_args()
    target = quantize_entry(args.name, args.calib, args.count)
    print(f"wrote {target} ({target.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
