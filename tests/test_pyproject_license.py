"""pyproject.toml follows PEP 639 (issue #48): ``project.license`` is an SPDX expression string,
``project.license-files`` lists the licence texts, and the deprecated setuptools-specific forms
(a license table, ``tool.setuptools.license-files``) are gone, so the build prints no
SetuptoolsDeprecationWarning. scripts/wheel_check.sh checks the build itself."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_license_is_an_spdx_expression_string(pyproject):
    lic = pyproject["project"]["license"]
    assert isinstance(lic, str), "project.license must be an SPDX expression string, not a table"
    # code and weights Apache-2.0, the bundled KITTI sample CC BY-NC-SA 3.0 (NOTICE, LICENSES/)
    assert lic == "Apache-2.0 AND CC-BY-NC-SA-3.0"
    ids = re.split(r"\s+(?:AND|OR|WITH)\s+", lic.strip("() "))
    assert all(re.fullmatch(r"[A-Za-z0-9.+-]+", i) for i in ids), ids


def test_each_license_in_the_expression_has_its_text():
    for spdx in ("Apache-2.0", "CC-BY-NC-SA-3.0"):
        assert (ROOT / "LICENSES" / f"{spdx}.txt").is_file()


def test_license_files_are_in_the_project_table(pyproject):
    files = pyproject["project"]["license-files"]
    assert isinstance(files, list) and files
    assert "NOTICE" in files and "LICENSES/*" in files
    for pattern in files:
        assert list(ROOT.glob(pattern)), f"license-files pattern {pattern!r} matches nothing"


def test_no_deprecated_setuptools_license_keys(pyproject):
    tool = pyproject.get("tool", {}).get("setuptools", {})
    assert "license-files" not in tool and "license-file" not in tool
    assert "License ::" not in " ".join(pyproject["project"].get("classifiers", []))


def test_build_backend_supports_pep_639(pyproject):
    requires = pyproject["build-system"]["requires"]
    setuptools_req = [r for r in requires if re.match(r"setuptools\b", r)]
    assert len(setuptools_req) == 1
    m = re.fullmatch(r"setuptools\s*>=\s*(\d+)(?:\.(\d+))?(?:\.(\d+))?", setuptools_req[0])
    assert m, setuptools_req
    assert tuple(int(g or 0) for g in m.groups()) >= (77, 0, 1)
    assert "wheel" not in requires  # setuptools >= 70.1 builds wheels itself


def test_sample_data_folders_are_listed_packages(pyproject):
    """setuptools treats each data folder inside a package as a package; one missing from
    ``packages`` draws a SetuptoolsDeprecationWarning ("Package would be ignored")."""
    packages = set(pyproject["tool"]["setuptools"]["packages"])
    base = ROOT / "pixer_cv"
    for d in sorted(p for p in base.rglob("*") if p.is_dir() and p.name != "__pycache__"):
        name = ".".join(("pixer_cv",) + d.relative_to(base).parts)
        if any(f.is_file() for f in d.iterdir()) and d.name.isidentifier():
            assert name in packages, f"{name} is a folder inside pixer_cv missing from packages"
