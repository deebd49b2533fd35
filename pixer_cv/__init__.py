"""pixer_cv — PIXER featureness as an OpenCV-compatible drop-in.

    import cv2, pixer_cv
    orb = pixer_cv.wrap(cv2.ORB_create())          # same methods and return types as ORB
    keypoints, descriptors = orb.detectAndCompute(image, None)

Nothing heavy happens at import: names below are resolved on first use.
"""
from __future__ import annotations

import os
from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "wrap": "pixer_cv.wrapper",
    "FeaturenessDetector": "pixer_cv.wrapper",
    "Pixer": "pixer_cv.runtime.pixer",
    "Featureness": "pixer_cv.runtime.pixer",
    "create": "pixer_cv.features",
    "available": "pixer_cv.features",
    "DetectorInputError": "pixer_cv.wrapper",
    "Policy": "pixer_cv.policies",
    "PolicyLike": "pixer_cv.policies",
    "Fixed": "pixer_cv.policies",
    "AreaKeep": "pixer_cv.policies",
    "Spread": "pixer_cv.policies",
    "parse_policy": "pixer_cv.policies",
    "spread": "pixer_cv.redistribute",
    "spread_indices": "pixer_cv.redistribute",
}

__all__ = sorted(_EXPORTS) + ["__version__"]

# A source checkout (``python -m pytest`` from the repo root imports this folder, not the
# installed package): ``pixer_cv.adapters`` is the top-level ``adapters/`` folder, mapped there
# at install time. Map that one name the same way here (a finder for exactly
# ``pixer_cv.adapters``): the package path itself is left alone, so ``pixer_cv.tests`` or
# ``pixer_cv.experiments`` do not import.
def _map_source_adapters() -> None:
    import importlib.abc
    import importlib.util
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    folder = os.path.join(root, "adapters")
    if (os.path.isdir(os.path.join(here, "adapters")) or not os.path.isfile(os.path.join(folder, "__init__.py"))
            or not os.path.isfile(os.path.join(root, "pyproject.toml"))):
        return

    class _SourceAdapters(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):  # noqa: D401 - importlib protocol
            if name != "pixer_cv.adapters":
                return None
            return importlib.util.spec_from_file_location(
                name, os.path.join(folder, "__init__.py"), submodule_search_locations=[folder])

    if not any(type(f).__name__ == "_SourceAdapters" for f in sys.meta_path):
        sys.meta_path.insert(0, _SourceAdapters())


_map_source_adapters()
del _map_source_adapters


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pixer_cv' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
