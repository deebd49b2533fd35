"""``pixer-cv export``: ONNX export of trained weights (default: the shipped ones), optionally
statically quantised to int8."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("export", help="export the inference network (ONNX, optionally int8)")
    p.add_argument("--weights", default=None, help="weight file (default: shipped 'default')")
    p.add_argument("--onnx", required=True, help="output .onnx path")
    p.add_argument("--height", type=int, default=None, help="fix the input height (cv2.dnn needs it)")
    p.add_argument("--width", type=int, default=None)
    p.add_argument("--int8", action="store_true",
                   help="write the statically quantised int8 graph (needs --calib)")
    p.add_argument("--calib", default=None,
                   help="folder of real photos for int8 calibration (e.g. your training images)")
    p.add_argument("--calib-count", type=int, default=40, help="calibration images used")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..runtime.onnx import export_onnx
    from ..runtime.pixer import Pixer

    if args.int8 and not args.calib:
        raise ValueError("--int8 needs --calib DIR: a folder of real images to calibrate the "
                         "activation ranges on (e.g. the training photos)")
    pixer = Pixer.load(args.weights)
    m = max(pixer.config.pad_multiple, pixer.config.stride)
    for name in ("height", "width"):
        v = getattr(args, name)
        if v is not None and (v <= 0 or v % m):
            raise ValueError(f"--{name} must be a positive multiple of {m}, got {v}")
    if args.int8:
        from ..runtime.quantize import calibration_images, quantize_onnx

        images = calibration_images(args.calib, args.calib_count)
        data = quantize_onnx(export_onnx(pixer.net, height=args.height, width=args.width), images,
                             preset=pixer.config.name, out=args.onnx)
        print(f"wrote {args.onnx} (int8, {len(data) / 1e3:.0f} kB, calibrated on {len(images)} "
              f"images); load it with Pixer.from_onnx")
        return 0
    data = export_onnx(pixer.net, args.onnx, height=args.height, width=args.width)
    print(f"wrote {args.onnx} ({len(data) / 1e3:.0f} kB); inputs must be padded to multiples of {m}")
    return 0
