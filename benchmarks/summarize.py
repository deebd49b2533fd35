"""Turn a pytest-benchmark JSON into a Markdown table of ratios measured in the same run.

    python benchmarks/summarize.py benchmarks/results/<isa>.json > benchmarks/results/<isa>.md
    python benchmarks/summarize.py --index benchmarks/results > benchmarks/RESULTS.md
"""
from __future__ import annotations

import json
import sys
from collections import defaultdict

from pixer_cv.features import HANDCRAFTED


def main(path: str) -> str:
    data = json.load(open(path))
    stats = {b["name"]: b["stats"] for b in data["benchmarks"]}
    groups = defaultdict(dict)
    for b in data["benchmarks"]:
        groups[b["group"]][b["name"]] = b["stats"]
    from pixer_cv import Pixer
    from pixer_cv.runtime.cpu import isa_summary

    lines = [f"Machine: {data['machine_info'].get('cpu', {}).get('brand_raw', '?')}, "
             f"{data['machine_info'].get('cpu', {}).get('count', '?')} cores; "
             f"{data['datetime']}", "",
             f"CPU instruction sets for int8: {isa_summary()}; backend the default model picked: "
             f"`{Pixer.from_pretrained().backend_name}`", "",
             "| group | benchmark | min ms | median ms |", "|---|---|---|---|"]
    for g in sorted(groups):
        for name, s in sorted(groups[g].items()):
            lines.append(f"| {g} | {name.replace('test_', '')} | {s['min'] * 1e3:.2f} | {s['median'] * 1e3:.2f} |")

    def ratio(a: str, b: str) -> str:
        if a not in stats or b not in stats:
            return "n/a"
        return (f"{stats[a]['min'] / stats[b]['min']:.2f} (min) / "
                f"{stats[a]['median'] / stats[b]['median']:.2f} (median)")

    lines += ["", "| ratio | value | target |", "|---|---|---|"]
    lines.append(f"| featureness(1241×376, default = onnxruntime int8) / ORB-2000 detectAndCompute | "
                 f"{ratio('test_featureness[default-1241x376]', 'test_detect_and_compute[ORB-bare]')} | ≤ 1.0 |")
    for b in ("onnxruntime", "torch", "cv2.dnn", "torch-bf16", "torch-channels-last"):
        lines.append(f"| featureness(1241×376, {b}) / ORB-2000 detectAndCompute | "
                     f"{ratio(f'test_featureness[{b}-1241x376]', 'test_detect_and_compute[ORB-bare]')} | |")
    lines.append(f"| featureness(1241×376, default, ½ scale) / ORB-2000 | "
                 f"{ratio('test_featureness_half_scale[0.5]', 'test_detect_and_compute[ORB-bare]')} | ≤ 1.0 |")
    targets = {"ORB": "≤ 1.25", "SIFT": "≤ 1.10", "FAST": "≤ 1.5", "GFTT": "≤ 1.5", "BRISK": "≤ 1.5"}
    for d in HANDCRAFTED:
        for v in ("wrapped", "wrapped-spread", "pixer", "pixer-half", "pixer-fp32", "pixer-sequential",
                  "pixer-torch"):
            lines.append(f"| {d} {v} / bare detectAndCompute | "
                         f"{ratio(f'test_detect_and_compute[{d}-{v}]', f'test_detect_and_compute[{d}-bare]')} | "
                         f"{targets.get(d, '') if v == 'wrapped' else ''} |")
    lines.append(f"| VO frame, default wrap() / bare (ORB, bundled sample) | "
                 f"{ratio('test_vo_frames[wrapped]', 'test_vo_frames[bare]')} | ≤ 1.0 |")
    lines.append(f"| VO frame with PIXER (`policy=\"pixer\"`) / bare (ORB) | "
                 f"{ratio('test_vo_frames[pixer]', 'test_vo_frames[bare]')} | reported |")
    lines.append(f"| VO frame, fewer-keypoints mode (`spread:0.5,pool=1`) / bare (ORB) | "
                 f"{ratio('test_vo_frames[pixer-half]', 'test_vo_frames[bare]')} | reported |")
    for d in ("FAST", "GFTT"):
        lines.append(f"| KLT VO frame, default wrap() / bare ({d}, bundled sample) | "
                     f"{ratio(f'test_klt_vo_frames[wrapped-{d}]', f'test_klt_vo_frames[bare-{d}]')} | "
                     f"{'≤ 1.15' if d == 'FAST' else 'reported'} |")
        lines.append(f"| KLT VO frame with PIXER / bare ({d}) | "
                     f"{ratio(f'test_klt_vo_frames[pixer-{d}]', f'test_klt_vo_frames[bare-{d}]')} | reported |")
    if "test_cold_start[wrapped]" in stats and "test_cold_start[bare]" in stats:
        extra = stats["test_cold_start[wrapped]"]["median"] - stats["test_cold_start[bare]"]["median"]
        lines.append(f"| fresh process: import pixer_cv + wrap + first ORB call, beyond bare (s, median) | "
                     f"{extra:.3f} s | ≤ 0.3 s |")
    for a in ("SILK", "XFEAT", "SUPERPOINT", "ALIKED", "DISK"):
        lines.append(f"| {a} / ORB-2000 detectAndCompute at 640×480 | "
                     f"{ratio(f'test_adapter_640x480[{a}]', 'test_adapter_640x480[ORB]')} | |")
    lines.append(f"| batch(8×640×480) / 8 single calls | "
                 f"{ratio('test_batch_throughput', 'test_single_throughput')} | |")
    lines.append("")
    lines.append(f"Peak memory (fresh process, max RSS): {peak_memory()}")
    return "\n".join(lines)


PEAK_CODE = """
import resource, numpy as np, torch, cv2
from pixer_cv import Pixer
from pixer_cv.runtime.weights import manifest
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
p = Pixer.from_pretrained() if 'default' in manifest() else Pixer()
img = np.random.default_rng(0).integers(0, 255, (376, 1241), dtype=np.uint8)
for _ in range(3): p.featureness(img)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"{after / 1024:.0f} MiB total after featureness(1241x376); {(after - before) / 1024:.0f} MiB above the imports")
"""


def peak_memory() -> str:
    import subprocess

    out = subprocess.run([sys.executable, "-c", PEAK_CODE], capture_output=True, text=True)
    return out.stdout.strip() or out.stderr.strip()[-300:]


def index(folder: str) -> str:
    """benchmarks/RESULTS.md: one line per CPU instruction set measured, with its headline ratio."""
    from pathlib import Path

    lines = ["# Benchmark results, one file per CPU instruction set", "",
             "Each file is one run of `bash benchmarks/run.sh` on a quiet machine of that kind (ratios are "
             "comparable within a file only). The int8 graph runs 7-bit integer kernels and float "
             "elsewhere, so VNNI and AVX2 CPUs compute the same integers but at different speeds.", "",
             "| instruction sets | file | machine | wrapped / bare ORB (median) |", "|---|---|---|---|"]
    for md in sorted(Path(folder).glob("*.md")):
        text = md.read_text().splitlines()
        machine = text[0].removeprefix("Machine: ") if text else "?"
        orb = next((ln.split("|")[2].strip() for ln in text
                    if ln.startswith("| ORB wrapped / bare detectAndCompute")), "n/a")
        lines.append(f"| {md.stem} | [`{md.name}`](results/{md.name}) | {machine} | {orb} |")
    return "\n".join(lines)


if __name__ == "__main__":
    if sys.argv[1] == "--index":
        print(index(sys.argv[2]))
    else:
        print(main(sys.argv[1]))
