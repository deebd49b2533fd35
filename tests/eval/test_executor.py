"""Executors (issue #37): the spec parser, the local pool and in-process paths giving the same
results in task order, a clear error without Ray; the Ray identity test is in the slow suite."""
from __future__ import annotations

import builtins
import csv
import importlib.util

import pytest

from pixer_cv.eval.executor import as_completed, open_executor, parse_executor, run_tasks


def _square(x, y=0):
    return x * x + y


def test_parse_executor():
    assert parse_executor(None) == ("local", None) and parse_executor("local") == ("local", None)
    assert parse_executor("ray") == ("ray", None) and parse_executor("RAY:auto") == ("ray", "auto")
    assert parse_executor("ray:ray://head:10001") == ("ray", "ray://head:10001")
    for bad in ("dask", "local:host", "ray:"):
        with pytest.raises(ValueError):
            parse_executor(bad)


def test_local_paths_agree_in_task_order():
    tasks = [(k, 1) for k in range(6)]
    seen = []
    assert run_tasks(_square, tasks, 1, "local", progress=seen.append) == [1, 2, 5, 10, 17, 26]
    assert seen == list(range(6))
    assert run_tasks(_square, tasks, 2, "local") == [1, 2, 5, 10, 17, 26]
    with open_executor("local", 2) as ex:
        futures = [ex.submit(_square, k) for k in range(4)]
        assert sorted(f.result() for f in as_completed(futures)) == [0, 1, 4, 9]
    with pytest.raises(ValueError, match="jobs"):
        with open_executor("local", 0):
            pass


def test_an_unreachable_address_is_refused_at_once():
    from pixer_cv.eval.executor import _reachable

    assert not _reachable("127.0.0.1:1") and not _reachable("ray://127.0.0.1:1")
    assert _reachable("auto")
    if importlib.util.find_spec("ray") is not None:
        with pytest.raises(ValueError, match="could not reach a Ray cluster at 127.0.0.1:1"):
            run_tasks(_square, [(1,)], 2, "ray:127.0.0.1:1")


def test_ray_missing_is_a_clear_error(monkeypatch):
    real = builtins.__import__

    def no_ray(name, *a, **k):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ImportError, match=r"pixer_cv\[cluster\]"):
        run_tasks(_square, [(1,)], 2, "ray")


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray not installed (pixer_cv[cluster])")
def test_ray_gives_the_local_table(tmp_path):
    """A local Ray instance (num_cpus = 2) runs the table's tasks: the same rows as the local
    pool (every column but the frame times)."""
    from pixer_cv.cli import main

    args = ["table", "sample", "--max-frames", "6", "--detectors", "ORB,FAST", "--seeds", "2", "--jobs", "2",
            "--quiet", "--variants", "baseline,pixer,spread"]
    assert main(args + ["--out", str(tmp_path / "local")]) == 0
    assert main(args + ["--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0

    def rows(d):
        with open(d / "table.csv") as fh:
            return [{k: v for k, v in r.items() if "ms" not in k} for r in csv.DictReader(fh)]

    assert rows(tmp_path / "local") == rows(tmp_path / "ray")
