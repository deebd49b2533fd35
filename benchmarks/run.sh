#!/usr/bin/env bash
# Runs the benchmark suite and writes one results file per CPU instruction set (ratios measured
# in one run): benchmarks/results/<isa>.md and .json, <isa> from pixer_cv.runtime.cpu.isa_slug()
# (e.g. x86_64-avx2, x86_64-avx512_vnni-avx512bw-avx2), and the index benchmarks/RESULTS.md.
# Run it on a quiet machine: the numbers are medians of one process.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
ISA=$("$PY" -c "from pixer_cv.runtime.cpu import isa_slug; print(isa_slug())")
mkdir -p benchmarks/results
"$PY" -m pytest benchmarks -q -p no:cacheprovider --benchmark-json "benchmarks/results/$ISA.json" \
  --benchmark-min-rounds 10 --benchmark-warmup on -o addopts=""
"$PY" benchmarks/summarize.py "benchmarks/results/$ISA.json" > "benchmarks/results/$ISA.md"
"$PY" benchmarks/summarize.py --index benchmarks/results > benchmarks/RESULTS.md
cat "benchmarks/results/$ISA.md"
