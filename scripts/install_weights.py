"""Copy a trained weight file into the package as the shipped 'default' and update the manifest.

    python scripts/install_weights.py runs/default/pixer_weights.pt [--name default]
"""
from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from pixer_cv.runtime.onnx import export_onnx
from pixer_cv.runtime.pixer import Pixer
from pixer_cv.runtime.weights import read_weights, sha256_of

WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "pixer_cv" / "weights"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("weights")
    ap.add_argument("--name", default="default")
    args = ap.parse_args()
    payload = read_weights(args.weights)            # validates the format
    target = WEIGHTS_DIR / f"{payload['preset']}_{args.name}.pt"
    if Path(args.weights).resolve() != target.resolve():
        shutil.copyfile(args.weights, target)
    manifest_path = WEIGHTS_DIR / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    onnx_target = target.with_suffix(".onnx")  # torch-free inference graph of the same weights
    export_onnx(Pixer(payload["preset"], weights=target, backend="torch").net, onnx_target)
    manifest[args.name] = {"file": target.name, "preset": payload["preset"], "sha256": sha256_of(target),
                           "bytes": target.stat().st_size, "meta": payload.get("meta", {}),
                           "onnx": {"file": onnx_target.name, "sha256": sha256_of(onnx_target),
                                    "bytes": onnx_target.stat().st_size}}
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    print(f"installed {target} ({target.stat().st_size / 1e3:.0f} kB) as {args.name!r}")


if __name__ == "__main__":
    main()
