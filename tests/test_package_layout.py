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
