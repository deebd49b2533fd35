"""Ctrl-C and SIGTERM stop a real ``--jobs 2`` sweep within seconds and leave no process
(issue #41 item 1): the command runs in its own session, and every process of that session is
looked up in /proc after it exits.

The child restores Python's SIGINT handler before the CLI starts (:data:`CHILD`): a process
started with SIGINT ignored (a background job of a script, e.g. the suite run as `pytest &`)
keeps it ignored, so without that the Ctrl-C case depended on how the suite was started."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")

ROOT = Path(__file__).resolve().parents[2]

CHILD = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
         "from pixer_cv.cli import main; sys.argv[0] = 'pixer-cv'; sys.exit(main())")
"""``python -m pixer_cv`` with SIGINT's default (Python's KeyboardInterrupt) restored first."""


def _stat(pid: int):
    """(ppid, session id) of a live process, or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    if fields[0] == "Z":  # a zombie is gone, its parent has not reaped it yet
        return None
    return int(fields[1]), int(fields[3])


def _live(field: int, value: int):
    """Live processes whose (ppid, session id)[field] equals ``value``."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None and st[field] == value:
                out.append(int(entry))
    return out


def _session(sid: int):
    return _live(1, sid)


def _children(pid: int):
    return _live(0, pid)


def _start(tmp_path: Path, command: str):
    out = tmp_path / "out"
    argv = [sys.executable, "-c", CHILD, command, "sample", "--detectors", "ORB,SIFT,BRISK,FAST",
            "--seeds", "5", "--jobs", "2", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    err = open(tmp_path / "stderr.txt", "w")  # a file: orphans holding a pipe would block a read
    proc = subprocess.Popen(argv, cwd=str(ROOT), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=err)
    err.close()
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # both workers (and the resource tracker) up and working
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it was interrupted: {(tmp_path / 'stderr.txt').read_text()}")
        if len(_children(proc.pid)) >= 3:
            break
        time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail("the workers never started")
    time.sleep(4.0)  # let them get into their tasks
    return proc, out


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_an_interrupted_sweep_exits_within_5_s_and_leaves_no_process(tmp_path, how):
    proc, out = _start(tmp_path, "table")
    t0 = time.monotonic()
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal sends: the whole group
    else:
        os.kill(proc.pid, signal.SIGTERM)  # what `kill PID` sends: the parent only
    try:
        rc = proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("still running 30 s after the signal")
    elapsed = time.monotonic() - t0
    err = (tmp_path / "stderr.txt").read_text()
    deadline = time.monotonic() + 2.0
    while _session(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _session(proc.pid)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert left == []
    assert elapsed < 5.0, elapsed
    assert rc == 130
    assert "pixer-cv table: interrupted: " in err and "tasks finished" in err, err
    assert len([ln for ln in err.splitlines() if "interrupted" in ln]) == 1
