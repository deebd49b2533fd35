#!/usr/bin/env bash
# The built distribution works on its own (issue #48): build the sdist and, from it, the wheel
# (python -m build), failing on any setuptools deprecation or packaging warning; install the wheel
# into a fresh venv outside the checkout (torch's CPU build first and constraints.txt, as
# scripts/setup.sh does); then, from a folder outside the checkout, run README.md's "one-line
# change" example (read from README.md now, so it cannot drift) and `pixer-cv demo --help`, and
# check that pixer_cv, its adapters, weights and sample are imported from the venv's
# site-packages, not from this checkout. pip's cache is used as usual. Exit 0 only if all pass.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd -P)
PYTHON=${PYTHON:-python3}
START=$(date +%s)

WORK=$(mktemp -d "${TMPDIR:-/tmp}/pixer_wheel_check.XXXXXX")
case "$WORK/" in "$ROOT"/*) echo "wheel_check: temp dir $WORK is inside the checkout" >&2; exit 1;; esac
if [ "${KEEP_WHEEL_CHECK:-0}" != "1" ]; then trap 'rm -rf "$WORK"' EXIT; fi
VENV="$WORK/venv"
step() { echo "wheel_check: [$(( $(date +%s) - START )) s] $*"; }
fail() { echo "wheel_check: FAILED: $*" >&2; exit 1; }
# run CMD... with its output in LOG; on failure show the log's tail
quiet() {
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then tail -n 40 "$log" >&2; fail "$* (log above)"; fi
}

# 1. a copy of the tracked and unignored files (building in the checkout would leave
#    pixer_cv.egg-info there); the sdist is built from it, the wheel from the sdist
mkdir -p "$WORK/src" "$WORK/dist" "$WORK/run"
git ls-files -z --cached --others --exclude-standard \
  | (while IFS= read -r -d '' f; do [ -e "$f" ] && printf '%s\0' "$f"; done) \
  | tar --null -T - -cf - | tar -xf - -C "$WORK/src"

step "venv $VENV"
"$PYTHON" -m venv "$VENV"
PY="$VENV/bin/python"
"$PY" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
quiet "$WORK/pip-build.log" "$PY" -m pip install -q build

step "python -m build (sdist, then the wheel from it)"
quiet "$WORK/build.log" "$PY" -m build --outdir "$WORK/dist" "$WORK/src"
grep -E "^\* Installed build dependency|^  - setuptools==|^Successfully built" "$WORK/build.log" || true
# setuptools' warnings come out as "WARNING ..." lines (the lowercase "warning: build_py:
# byte-compiling is disabled" is not one); a data folder absent from `packages` is a
# SetuptoolsDeprecationWarning whose text does not say "deprecated"
if grep -nE "^WARNING|SetuptoolsDeprecationWarning" "$WORK/build.log" ||
   grep -niE "deprecat|would be ignored|absent from the .packages" "$WORK/build.log"; then
  fail "the build printed the warnings above (full log: $WORK/build.log; KEEP_WHEEL_CHECK=1 keeps it)"
fi
WHEEL=$(ls "$WORK"/dist/pixer_cv-*.whl)
SDIST=$(ls "$WORK"/dist/pixer_cv-*.tar.gz)
step "built $(basename "$SDIST") $(basename "$WHEEL")"

# the wheel carries its data and licence texts
"$PY" - "$WHEEL" <<'EOF' || fail "the wheel lacks files"
import sys, zipfile
names = set(zipfile.ZipFile(sys.argv[1]).namelist())
need = ["pixer_cv/py.typed", "pixer_cv/weights/lite_default.pt", "pixer_cv/weights/lite_default.onnx",
        "pixer_cv/weights/lite_default.int8.onnx", "pixer_cv/weights/manifest.json",
        "pixer_cv/weights/MODEL_CARD.md", "pixer_cv/adapters/__init__.py",
        "pixer_cv/samples/kitti00_sample/poses.txt", "pixer_cv/samples/kitti00_sample/calib.txt",
        "pixer_cv/samples/kitti00_sample/timestamps.txt",
        "pixer_cv/samples/kitti00_sample/ATTRIBUTION.md"]
lic = ["NOTICE", "LICENSES/Apache-2.0.txt", "LICENSES/CC-BY-NC-SA-3.0.txt"]
need += [f"pixer_cv-0.1.0.dist-info/licenses/{f}" for f in lic]
missing = [n for n in need if n not in names]
images = [n for n in names if n.startswith("pixer_cv/samples/kitti00_sample/images/")]
print(f"wheel_check: wheel has {len(names)} files, {len(images)} sample images")
if missing or len(images) != 35:
    sys.exit(f"missing: {missing}; sample images: {len(images)} (expected 35)")
EOF

step "install torch==2.13.0 (CPU), then the wheel with -c constraints.txt"
"$PY" -m pip install -q "torch==2.13.0" >"$WORK/pip-torch.log" 2>&1 || \
  quiet "$WORK/pip-torch.log" "$PY" -m pip install -q "torch==2.13.0" \
    --index-url https://download.pytorch.org/whl/cpu
quiet "$WORK/pip-wheel.log" "$PY" -m pip install -q -c "$ROOT/constraints.txt" "$WHEEL"

# 2. from outside the checkout, with nothing of it on the path
cd "$WORK/run"
unset PYTHONPATH PYTHONHOME PYTHONSTARTUP
export PYTHONNOUSERSITE=1

step "pixer_cv is the installed copy"
"$PY" - "$ROOT" <<'EOF' || fail "pixer_cv is not imported from the venv's site-packages"
import sys, sysconfig
from importlib import metadata
from pathlib import Path
root = Path(sys.argv[1]).resolve()
site = Path(sysconfig.get_paths()["purelib"]).resolve()
import pixer_cv, pixer_cv.adapters
from pixer_cv.data.sequences import sample_path
import pixer_cv.weights
files = {"pixer_cv": pixer_cv.__file__, "pixer_cv.adapters": pixer_cv.adapters.__file__,
         "pixer_cv.weights": pixer_cv.weights.__file__, "sample_path()": str(sample_path())}
bad = False
for name, f in files.items():
    p = Path(f).resolve()
    inside = p.is_relative_to(site) and not p.is_relative_to(root)
    print(f"wheel_check:   {name}: {p}{'' if inside else '   <-- NOT in ' + str(site)}")
    bad |= not inside
dist = metadata.distribution("pixer_cv")
direct = dist.read_text("direct_url.json") or ""
if '"editable": true' in direct:
    print("wheel_check:   installed editable"); bad = True
print(f"wheel_check:   License-Expression: {dist.metadata['License-Expression']}")
bad |= dist.metadata["License-Expression"] != "Apache-2.0 AND CC-BY-NC-SA-3.0"
sys.exit(1 if bad else 0)
EOF

step "README.md's one-line change example"
# the first ```python block after the "## The one-line change" heading
awk '/^## The one-line change[[:space:]]*$/ {sec=1; next}
     sec && /^## / {exit}
     sec && !inb && /^```python[[:space:]]*$/ {inb=1; next}
     inb && /^```[[:space:]]*$/ {exit}
     inb {print}' "$ROOT/README.md" >"$WORK/run/readme_example.py"
[ -s "$WORK/run/readme_example.py" ] || fail "no python block under '## The one-line change' in README.md"
OUT=$("$PY" "$WORK/run/readme_example.py" 2>"$WORK/example.err") || \
  { cat "$WORK/run/readme_example.py" "$WORK/example.err" >&2; fail "the README example exits non-zero"; }
echo "wheel_check:   printed: $OUT"
# the README states what its last print gives: `print(...)  # 2000 (2000, 32): ...`
EXPECTED=$(grep -E '^print\(.*#' "$WORK/run/readme_example.py" | tail -n 1 | sed -E 's/^[^#]*#[[:space:]]*//; s/:.*$//')
if [ -n "$EXPECTED" ] && [ "$OUT" != "$EXPECTED" ]; then
  fail "the README example printed '$OUT', README.md says '$EXPECTED'"
fi

step "pixer-cv demo --help"
"$VENV/bin/pixer-cv" demo --help >"$WORK/demo-help.txt" 2>&1 || \
  { cat "$WORK/demo-help.txt" >&2; fail "pixer-cv demo --help exits non-zero"; }
head -n 1 "$WORK/demo-help.txt" | sed 's/^/wheel_check:   /'
head -n 1 "$VENV/bin/pixer-cv" | grep -qF "$VENV/bin/python" || fail "pixer-cv does not run the venv's python"

step "OK"
if [ "${KEEP_WHEEL_CHECK:-0}" != "1" ]; then
  cd /
  rm -rf "$WORK"
  step "removed $WORK"
fi
