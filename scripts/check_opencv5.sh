#!/usr/bin/env bash
# Manual check on OpenCV 5.x (BRISK/AKAZE absent from the main wheel): builds .venv-cv5 and runs
# the core tests there. BRISK cases skip with a reason; create("BRISK") raises a clear ValueError.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv-cv5
.venv-cv5/bin/pip install -q torch==2.13.0
.venv-cv5/bin/pip install -q "opencv-python-headless==5.1.0.95" ".[dev]"
.venv-cv5/bin/python -m pytest -q tests/test_wrapper.py tests/test_policies.py tests/runtime/test_pixer.py \
  tests/test_overdetect.py tests/test_count_contract.py tests/test_no_escape_matrix.py
