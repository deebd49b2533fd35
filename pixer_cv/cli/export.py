"""``pixer-cv export``: ONNX export of trained weights (default: the shipped ones)."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("export", help="export the inference network (ONNX)")
    p.add_argument("--weights", default=None, help="weight file (default: shipped 'default')")
    p.add_argument("--onnx", required=True, help="output .onnx path")
    p.add_argument("--height", type=int, default=None, help="fix the input height (cv2.dnn needs it)")
    p.add_argument("--width", type=int, default=None)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..runtime.onnx import export_onnx
    from ..runtime.pixer import Pixer

    pixer = Pixer.from_pretrained() if args.weights is None else Pixer.load(args.weights)
    m = max(pixer.config.pad_multiple, pixer.config.stride)
    for name in ("height", "width"):
        v = getattr(args, name)
        if v is not None and (v <= 0 or v % m):
            raise ValueError(f"--{name} must be a positive multiple of {m}, got {v}")
    data = export_onnx(pixer.net, args.onnx, height=args.height, width=args.width)
    print(f"wrote {args.onnx} ({len(data) / 1e3:.0f} kB); inputs must be padded to multiples of {m}")
    return 0
