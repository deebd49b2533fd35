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
}

__all__ = sorted(_EXPORTS) + ["__version__"]

# A source checkout (``python -m pytest`` from the repo root imports this folder, not the
# installed package): ``pixer_cv.adapters`` is the top-level ``adapters/`` folder, mapped there
# at install time; map it the same way here so both runs import the same modules.
_here = os.path.dirname(os.path.abspath(__file__))
_root = os.path.dirname(_here)
if (not os.path.isdir(os.path.join(_here, "adapters"))
        and os.path.isfile(os.path.join(_root, "adapters", "__init__.py"))
        and os.path.isfile(os.path.join(_root, "pyproject.toml"))):
    __path__.append(_root)
del _here, _root


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pixer_cv' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
