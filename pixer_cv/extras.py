"""How to install an optional part of pixer_cv, said the way that works where it runs.

A checkout (``pyproject.toml`` beside the package: ``bash scripts/setup.sh`` made an editable
install) installs an extra from the checkout; an installed wheel from the package index.
"""
from __future__ import annotations

import importlib.util
import os
import sys

EXTRAS = {"ray": "cluster", "matplotlib": "viz", "onnx": "onnx", "onnxruntime": "onnx"}
"""Optional module → the extra that brings it."""


def checkout_root() -> str:
    """The checkout this package runs from ('' for an installed wheel)."""
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    return root if os.path.isfile(os.path.join(root, "pyproject.toml")) else ""


def install_command(extra: str) -> str:
    """The command that installs ``extra``: ``python -m pip install -e 'ROOT[extra]'`` from a
    checkout, else ``python -m pip install 'pixer_cv[extra]'`` (``python`` = this interpreter)."""
    root = checkout_root()
    target = f"{root}[{extra}]" if root else f"pixer_cv[{extra}]"
    return f"{sys.executable} -m pip install {'-e ' if root else ''}'{target}'"


def missing(module: str) -> bool:
    """Whether ``module`` cannot be imported (looked up, not imported)."""
    return importlib.util.find_spec(module) is None


def needs(module: str, what: str) -> None:
    """ValueError in one line when ``module`` is missing: ``what`` needs it, and the command that
    installs it."""
    if missing(module):
        raise ValueError(f"{what} needs {module}, which is not installed: {install_command(EXTRAS.get(module, module))}")
