"""The planted-bug tool (scripts/mutation_check.py): its locators on a small tree, and every
planted bug still applying to exactly one place of the package with tests that exist (so a
refactor that moves or rewrites the code shows up here, not only when the tool is run)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("mutation_check", ROOT / "scripts" / "mutation_check.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutation_check"] = mod   # dataclasses resolve their module by name
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop("mutation_check", None)


@pytest.fixture
def tree(tmp_path):
    (tmp_path / "pixer_cv" / "sub").mkdir(parents=True)
    (tmp_path / "pixer_cv" / "a.py").write_text("x = 1\ny = x + 1\nz=2\n")
    (tmp_path / "pixer_cv" / "sub" / "b.py").write_text("w = 0\n\ny = x + 1\n")
    (tmp_path / "tests" / "deep").mkdir(parents=True)
    (tmp_path / "tests" / "test_a.py").write_text(
        "def test_one():\n    pass\n\n\nclass TestK:\n    def test_two(self):\n        pass\n")
    (tmp_path / "tests" / "deep" / "test_b.py").write_text("def test_one():\n    pass\n")
    return tmp_path


def test_code_pattern_ignores_whitespace(tool):
    import re

    rx = re.compile(tool.code("z = 2"))
    assert rx.search("z=2") and rx.search("z  =\t2") and not rx.search("z = 3")
    assert re.compile(tool.code("a[:, 0] + 0.5")).search("a[:,0]+0.5")


def test_resolve_one_match_anywhere_in_the_package(tool, tree):
    r = tool.resolve(tool.M("n", tool.code("z = 2"), "z = 3", "test_one"), tree)
    assert r.status is None and r.path == tree / "pixer_cv" / "a.py"
    assert r.new_text == "x = 1\ny = x + 1\nz = 3\n" and r.where == "pixer_cv/a.py:3"
    # the test is found by name in every file that defines it
    assert r.nodeids == ("tests/deep/test_b.py::test_one", "tests/test_a.py::test_one")
    # a pattern in a sub-package, with a group in the replacement
    r = tool.resolve(tool.M("n", r"^w = (\d)$", r"w = \1\1", "test_one"), tree)
    assert r.status is None and r.new_text == "w = 00\n\ny = x + 1\n" and r.where == "pixer_cv/sub/b.py:1"


def test_resolve_stale_and_ambiguous(tool, tree):
    r = tool.resolve(tool.M("n", tool.code("y = x + 1"), "y = x", "test_one"), tree)
    assert r.status == "AMBIGUOUS" and "2 times" in r.reason
    assert "pixer_cv/a.py:2" in r.reason and "pixer_cv/sub/b.py:3" in r.reason
    assert tool.resolve(tool.M("n", "nothing_like_this", "x", "test_one"), tree).status == "STALE"
    r = tool.resolve(tool.M("n", tool.code("z = 2"), "z=2", "test_one"), tree)
    assert r.status == "STALE" and "unchanged" in r.reason
    r = tool.resolve(tool.M("n", tool.code("z = 2"), "z = 3", "test_one", "test_gone"), tree)
    assert r.status == "STALE" and "test_gone" in r.reason


def test_locate_test_methods_of_test_classes(tool, tree):
    assert tool.locate_test(tree, "test_two") == ["tests/test_a.py::TestK::test_two"]
    assert tool.locate_test(tree, "TestK::test_two") == ["tests/test_a.py::TestK::test_two"]
    assert tool.locate_test(tree, "Other::test_two") == []
    assert tool.locate_test(tree, "test_t") == []   # whole names only


def test_every_planted_bug_applies_once_and_names_existing_tests(tool):
    names = [m.name for m in tool.MUTATIONS]
    assert len(names) == len(set(names)) and len(names) >= 28
    bad = {}
    for m in tool.MUTATIONS:
        r = tool.resolve(m)
        if r.status:
            bad[m.name] = f"{r.status}: {r.reason}"
        else:
            assert r.nodeids and r.new_text
    assert not bad, bad


def test_list_exits_zero_when_everything_applies(tool, capsys):
    assert tool.main(["--list", "--only", "RPE min_motion inclusive"]) == 0
    out = capsys.readouterr().out
    assert "pixer_cv/eval/metrics.py:" in out and "test_rpe_min_motion_is_strict" in out
    assert tool.main(["--only", "no such bug"]) == 2
