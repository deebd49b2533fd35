"""report: medians, number formatting and the one atomic text write (issue #47 item 3: the
temporary name carries the process id, writers never collide, nothing is left behind)."""
from __future__ import annotations

import math
import multiprocessing
import os
import re
from pathlib import Path

import pytest

from pixer_cv.eval.report import fmt, md_table, median, write_text_atomic


def test_median_fmt_and_table():
    assert median([3, 1, 2]) == 2.0 and median([1, 2]) == 1.5 and math.isnan(median([]))
    assert fmt(0.12345) == "0.123" and fmt(123.45) == "123.5" and fmt(7) == "7"
    assert md_table(["a", "b"], [[1, 0.5]]) == ["| a | b |", "|---|---|", "| 1 | 0.500 |"]


def _capture_replace(monkeypatch):
    calls = []
    real = os.replace

    def spy(src, dst):
        calls.append((Path(src), Path(dst), Path(src).read_text(encoding="utf-8")))
        real(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    return calls


def test_the_temporary_name_has_the_process_id_and_sits_beside_the_file(tmp_path, monkeypatch):
    calls = _capture_replace(monkeypatch)
    target = tmp_path / "run.kitti"
    assert write_text_atomic(target, "1 2 3\n") == target
    assert write_text_atomic(str(target), "4 5 6\n") == target
    assert len(calls) == 2
    pattern = re.compile(rf"\.run\.kitti\.{os.getpid()}\.[0-9a-f]{{16}}\.tmp")
    for (src, dst, text), expected in zip(calls, ["1 2 3\n", "4 5 6\n"]):
        assert src.parent == tmp_path and dst == target
        assert pattern.fullmatch(src.name), src.name
        assert text == expected  # the whole text was in the temporary file before the rename
    assert calls[0][0] != calls[1][0]  # two writes of one process: two names
    assert target.read_text(encoding="utf-8") == "4 5 6\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.kitti"]


def test_a_second_write_in_flight_in_the_same_process_does_not_collide(tmp_path, monkeypatch):
    """A write that starts while another of the same file (same process, e.g. another thread)
    sits between its temporary file and its rename: with a name of the pid alone, the inner
    write renamed the outer one's temporary file away and the outer rename raised
    FileNotFoundError. Now the outer write, the later rename, wins."""
    target = tmp_path / "partial.json"
    real = os.replace
    order = []

    def interleave(src, dst):
        if not order:
            order.append("outer")
            write_text_atomic(target, "inner\n")  # runs to its own rename first
            order.append("inner done")
        real(src, dst)

    monkeypatch.setattr(os, "replace", interleave)
    write_text_atomic(target, "outer\n")
    assert order == ["outer", "inner done"]
    assert target.read_text(encoding="utf-8") == "outer\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["partial.json"]


def test_a_failed_write_leaves_no_temporary_file_and_the_old_text(tmp_path):
    target = tmp_path / "gt.tum"
    write_text_atomic(target, "old\n")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(target, "half \ud800 written")  # a lone surrogate: not UTF-8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gt.tum"]
    assert target.read_text(encoding="utf-8") == "old\n"


def test_it_creates_several_missing_parent_folders(tmp_path):
    target = tmp_path / "a" / "b" / "c" / "seq 00" / "out.txt"
    assert not (tmp_path / "a").exists()
    assert write_text_atomic(target, "x\n") == target
    assert target.read_text(encoding="utf-8") == "x\n"
    assert [p.name for p in target.parent.iterdir()] == ["out.txt"]
    write_text_atomic(target, "y\n")  # the folders now exist: no error
    assert target.read_text(encoding="utf-8") == "y\n"


TEXTS = {w: "".join(f"writer {w} line {i:06d} " + "xyz"[w] * 60 + "\n" for i in range(3000)) for w in (0, 1)}
"""Two texts of ~210 kB each: far more than one write() call, so a mixture would show."""


def _writer(args):
    path, w, times = args
    for _ in range(times):
        write_text_atomic(path, TEXTS[w])
    return os.getpid()


def test_two_processes_writing_one_file_end_with_one_complete_text(tmp_path):
    target = tmp_path / "out" / "same.txt"
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(2) as pool:
        pending = pool.map_async(_writer, [(target, 0, 150), (target, 1, 150)])
        seen = set()
        while not pending.ready():  # a reader meanwhile: only whole texts, ever
            try:
                text = target.read_text(encoding="utf-8")
            except FileNotFoundError:
                continue
            assert text in (TEXTS[0], TEXTS[1]), "a mixture or a half-written file"
            seen.add(text == TEXTS[1])  # which texts the reader met (not asserted: timing)
        pids = pending.get(timeout=300)
    assert len(set(pids)) == 2 and os.getpid() not in pids
    assert target.read_text(encoding="utf-8") in (TEXTS[0], TEXTS[1])
    assert [p.name for p in target.parent.iterdir()] == ["same.txt"]  # no .tmp left


def test_a_second_ctrl_c_in_the_rename_and_its_cleanup_leaves_no_temporary_file(tmp_path, monkeypatch):
    """An interrupted run writes what it finished; the impatient user presses Ctrl-C again,
    once during the rename and once more during the cleanup of the temporary file. Before:
    the first landed in ``os.replace``, the second in the cleanup's ``os.unlink``, and
    ``.partial.json.<pid>.<hex>.tmp`` stayed. Now both wait for the write: it completes, no
    temporary file is left, and the Ctrl-C is not lost (``KeyboardInterrupt`` after it)."""
    import signal

    target = tmp_path / "table.partial.json"
    write_text_atomic(target, "old\n")
    real_replace, real_unlink = os.replace, os.unlink
    pressed = []

    def ctrl_c(real):
        def press(*args):
            pressed.append(real.__name__)
            os.kill(os.getpid(), signal.SIGINT)  # Python runs the handler before the next line
            return real(*args)
        return press

    monkeypatch.setattr(os, "replace", ctrl_c(real_replace))
    monkeypatch.setattr(os, "unlink", ctrl_c(real_unlink))
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # even where SIGINT is ignored
    try:
        with pytest.raises(KeyboardInterrupt):
            write_text_atomic(target, "finished rows\n")
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.undo()
    assert pressed[0] == "replace"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.partial.json"]
    assert target.read_text(encoding="utf-8") == "finished rows\n"


def test_signals_deferred_raises_a_held_signal_after_the_block_and_restores_the_handler():
    import signal

    from pixer_cv.eval.report import signals_deferred

    seen = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: seen.append(("handler", s)))
    try:
        with signals_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            seen.append("block ends")
        assert seen == ["block ends", ("handler", signal.SIGTERM)]
        assert signal.getsignal(signal.SIGTERM) is not None and signal.getsignal(signal.SIGTERM) != signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, previous)
