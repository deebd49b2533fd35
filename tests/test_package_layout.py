"""The package path is pixer_cv's own (issue #29): in a source checkout only
``pixer_cv.adapters`` is mapped to the top-level ``adapters/`` (as the install does)."""
from __future__ import annotations

import importlib
from pathlib import Path

import pytest

import pixer_cv


@pytest.mark.parametrize("name", ["pixer_cv.tests", "pixer_cv.experiments", "pixer_cv.benchmarks",
                                  "pixer_cv.scripts", "pixer_cv.examples"])
def test_repo_folders_are_not_pixer_cv_modules(name):
    with pytest.raises(ImportError):
        importlib.import_module(name)


def test_adapters_import_from_this_tree():
    adapters = importlib.import_module("pixer_cv.adapters")
    here = Path(pixer_cv.__file__).resolve().parent
    assert Path(adapters.__file__).resolve().parent.name == "adapters"
    assert Path(adapters.__file__).resolve().parent.parent in (here, here.parent)
    assert all(Path(p).name != here.parent.name for p in pixer_cv.__path__)


def test_the_checkout_is_what_runs_from_any_folder(tmp_path):
    """scripts/setup.sh installs editable (issue #41): ``pixer-cv`` and a script run from
    another folder import this checkout, not a stale copy in site-packages."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, "-c", "import pixer_cv, pixer_cv.adapters as a; "
                          "print(pixer_cv.__file__); print(a.__file__)"],
                         cwd=str(tmp_path), env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    paths = [Path(p).resolve() for p in out.stdout.split()]
    assert paths == [root / "pixer_cv" / "__init__.py", root / "adapters" / "__init__.py"], \
        "pixer_cv is installed non-editable: run scripts/setup.sh (pip install -e)"
