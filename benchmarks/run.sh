#!/usr/bin/env bash
# Runs the benchmark suite and writes benchmarks/RESULTS.md (ratios measured in one run).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
"$PY" -m pytest benchmarks -q -p no:cacheprovider --benchmark-json benchmarks/bench.json \
  --benchmark-min-rounds 10 --benchmark-warmup on -o addopts=""
"$PY" benchmarks/summarize.py benchmarks/bench.json > benchmarks/RESULTS.md
cat benchmarks/RESULTS.md
