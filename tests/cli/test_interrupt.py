"""Ctrl-C and SIGTERM stop a real ``--jobs 2`` sweep within seconds, leave no process and keep
what finished (issues #41 item 1, #47 item 3): the command runs in its own session, the signal
is sent once its progress bar shows a finished task, and every process of that session is
looked up in /proc after it exits.

The child restores Python's SIGINT handler before the CLI starts (:data:`CHILD`): a process
started with SIGINT ignored (a background job of a script, ``nohup``-like runners) keeps it
ignored, so without that the Ctrl-C case would depend on how the test suite itself was started.
"""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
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

DETECTORS = "ORB,SIFT,BRISK,FAST,GFTT,AKAZE"
"""Six sequence x detector blocks on 2 workers: after the first finishes, at least two rounds remain."""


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


FINISHED = re.compile(r"\| *([1-9]\d*)/(\d+) \[")
"""tqdm's count in the progress bar: at least one task finished."""


def _start(tmp_path: Path, args, ready=None, timeout_s: float = 180.0):
    """Start ``pixer-cv ARGS`` in its own session; return once ``ready(stderr text)`` (default:
    the progress bar counts a finished task). Fails when the run ends first."""
    ready = ready or FINISHED.search
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    err_path = tmp_path / "stderr.txt"
    err = open(err_path, "w")  # a file: orphans holding a pipe would block a read
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *map(str, args)], cwd=str(ROOT), env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=err)
    err.close()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if ready(err_path.read_text(errors="replace")):
            return proc
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it was interrupted: {err_path.read_text()}")
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail(f"no finished task within {timeout_s} s: {err_path.read_text()}")


def _send(proc, how: str) -> None:
    """The signal, as each sender sends it."""
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal sends: the whole group
    elif how == "ctrl-c-repeated":  # an impatient user: Ctrl-C again and again while it stops
        os.killpg(proc.pid, signal.SIGINT)
        while proc.poll() is None:
            time.sleep(0.02)
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                break
    elif how == "sigterm":
        os.kill(proc.pid, signal.SIGTERM)  # what `kill PID` sends: the parent only
    elif how == "sigterm-group":
        # systemd / Slurm: SIGTERM to every process of the group; the worst order, the workers
        # (and the resource tracker) first, gone before the parent hears of it
        kids = _children(proc.pid)
        for pid in kids:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 10
        while any(_stat(pid) for pid in kids) and time.monotonic() < deadline:
            time.sleep(0.05)
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:  # it had already stopped
            pass
    else:
        raise ValueError(how)


def _stop(tmp_path: Path, proc, how: str):
    """Send ``how``; return (exit status, stderr, seconds to exit) once the run and every
    process of its session are gone."""
    t0 = time.monotonic()
    _send(proc, how)
    try:
        rc = proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("still running 30 s after the signal")
    elapsed = time.monotonic() - t0
    deadline = time.monotonic() + 2.0
    while _session(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _session(proc.pid)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert left == [], "processes of the run outlived it"
    return rc, (tmp_path / "stderr.txt").read_text(errors="replace"), elapsed


def _one_line(err: str, command: str) -> str:
    """The one 'interrupted' line (there must be exactly one), without tqdm's carriage returns."""
    lines = [ln.rsplit("\r", 1)[-1] for ln in err.splitlines() if "interrupted" in ln]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"pixer-cv {command}: interrupted: "), err
    assert "Traceback" not in err, err
    return lines[0]


def _finished(line: str, unit: str = "tasks"):
    m = re.search(rf"(\d+) of (\d+) {unit} finished; partial output in (\S+)(; .*)?$", line)
    assert m, line
    return int(m.group(1)), int(m.group(2)), Path(m.group(3))


def _no_tmp(folder: Path) -> None:
    assert [p.name for p in folder.rglob("*.tmp")] == [], "a temporary file was left"


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm", "sigterm-group", "ctrl-c-repeated"])
def test_an_interrupted_table_exits_within_5_s_keeps_what_finished_and_leaves_no_process(tmp_path, how):
    """``table --jobs 2``: Ctrl-C (SIGINT to the group), SIGTERM to the parent, SIGTERM to the
    group with the workers dying first (before: a BrokenProcessPool traceback, exit 1, no
    partial output) and Ctrl-C pressed again and again during the stop (before: the stop or
    the partial write was cut short) all exit 130 within 5 s with one line naming the partial
    table, which holds every block that had finished."""
    out = tmp_path / "out"
    proc = _start(tmp_path, ["table", "sample", "--detectors", DETECTORS, "--seeds", "1",
                             "--max-frames", "6", "--jobs", "2", "--out", out])
    rc, err, elapsed = _stop(tmp_path, proc, how)
    assert rc == 130, err
    done, total, partial = _finished(_one_line(err, "table"))
    assert 1 <= done < total == 6 and partial == out / "table.partial.csv"
    with open(partial, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len({(r["sequence"], r["detector"]) for r in rows}) == done  # whole blocks only
    assert not (out / "table.csv").exists()
    _no_tmp(out)
    assert elapsed < 5.0, elapsed


def _broken_copy(tmp_path: Path) -> Path:
    """The sample sequence with frame 2 not an image: its task raises in the worker (the parent
    only lists the frames)."""
    from pixer_cv.data.sequences import sample_path

    broken = tmp_path / "broken"
    shutil.copytree(sample_path(), broken)
    sorted((broken / "images").iterdir())[2].write_bytes(b"not an image")
    return broken


@pytest.mark.parametrize("command", ["table", "pose-quality"])
def test_a_task_that_raises_keeps_the_finished_results_and_is_named_in_one_line(tmp_path, command):
    """Issue #47 item 3, a real ``--jobs 2`` run of two sequences, one with a frame that is not
    an image: the other sequence's task runs to the end, its results are the partial output,
    and the one error line names the failing task and its error; exit 1. Before: the error
    alone (exit 2, no task named, no partial output; another exception type: a traceback)."""
    broken, out = _broken_copy(tmp_path), tmp_path / "out"
    if command == "table":
        args = ["table", "sample", broken, "--detectors", "ORB", "--seeds", "1", "--max-frames", "4",
                "--variants", "baseline,default", "--jobs", "2", "--out", out, "--quiet"]
        failing, partial = "broken ORB", out / "table.partial.csv"
    else:
        args = ["pose-quality", "sample", broken, "--detectors", "ORB", "--seeds", "1", "--frames", "0:4",
                "--jobs", "2", "--out", out, "--quiet"]
        failing, partial = f"{broken} ORB", out / "pose_quality.partial.json"
    run = subprocess.run([sys.executable, "-c", CHILD, *map(str, args)], cwd=str(ROOT),
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    (line,) = [ln for ln in run.stderr.splitlines() if "error" in ln]
    assert line == (f"pixer-cv {command}: error: {failing} failed: ValueError: could not decode image: "
                    f"{sorted((broken / 'images').iterdir())[2]}; 1 of 2 tasks finished; "
                    f"partial output in {partial}"), line
    if command == "table":
        with open(partial, newline="", encoding="utf-8") as f:
            kept = {(r["sequence"], r["detector"], r["variant"]) for r in csv.DictReader(f)}
        assert kept == {("kitti00_sample", "ORB", "baseline"), ("kitti00_sample", "ORB", "default")}
    else:
        kept = json.loads(partial.read_text())
        assert [(r["sequence"], r["detector"]) for r in kept] == [("kitti00_sample", "ORB")]
    _no_tmp(out)


def test_an_interrupted_vo_keeps_the_finished_seeds_summary(tmp_path):
    """``vo --seeds N --json OUT`` (one process): SIGTERM once seed 0 has finished. Before: exit
    130 and nothing written (the seeds that finished were lost)."""
    out = tmp_path / "out"
    proc = _start(tmp_path, ["vo", "sample", "--seeds", "1000", "--max-frames", "4", "--json", out / "vo.json"],
                  ready=re.compile(r"seed [1-9]").search)  # seed 1's progress bar: seed 0 finished
    rc, err, _ = _stop(tmp_path, proc, "sigterm")
    assert rc == 130, err
    done, total, partial = _finished(_one_line(err, "vo"), "seeds")
    assert 1 <= done < total == 1000 and partial == out / "vo.partial.json"
    summary = json.loads(partial.read_text())
    assert summary["seeds"] == len(summary["per_seed"]) == len(summary["rmse_m_per_seed"]) == done
    assert summary["seeds_planned"] == 1000 and summary["interrupted"] is True
    from statistics import median

    assert summary["rmse_m"] == pytest.approx(median(summary["rmse_m_per_seed"]), nan_ok=True)  # of those
    assert not (out / "vo.json").exists()
    _no_tmp(out)


def test_an_interrupted_match_quality_keeps_the_finished_detectors(tmp_path):
    """``match-quality --jobs 2``, Ctrl-C once the (new) progress bar counts a finished detector."""
    out = tmp_path / "out"
    dets = ["ORB", "SIFT", "BRISK", "FAST", "GFTT"]
    proc = _start(tmp_path, ["match-quality", "sample", "--min-baseline", "0.5", "--stride", "6",
                             "--detectors", ",".join(dets), "--jobs", "2", "--out", out])
    rc, err, elapsed = _stop(tmp_path, proc, "ctrl-c")
    assert rc == 130, err
    done, total, partial = _finished(_one_line(err, "match-quality"))
    assert 1 <= done < total == 5 and partial == out / "match_quality.partial.json"
    kept = json.loads(partial.read_text())
    assert len(kept) == done and set(kept) <= set(dets) and all("all" in r for r in kept.values())
    assert not (out / "match_quality.json").exists()
    _no_tmp(out)
    assert elapsed < 5.0, elapsed


def test_an_interrupted_pose_quality_keeps_the_finished_rows(tmp_path):
    """``pose-quality --jobs 2``, SIGTERM to the group with the workers dying first."""
    out = tmp_path / "out"
    dets = ["ORB", "SIFT", "BRISK", "FAST", "GFTT"]
    proc = _start(tmp_path, ["pose-quality", "sample", "--detectors", ",".join(dets), "--seeds", "1",
                             "--frames", "0:6", "--jobs", "2", "--out", out])
    rc, err, _ = _stop(tmp_path, proc, "sigterm-group")
    assert rc == 130, err
    done, total, partial = _finished(_one_line(err, "pose-quality"))
    assert 1 <= done < total == 5 and partial == out / "pose_quality.partial.json"
    rows = json.loads(partial.read_text())
    assert len(rows) == done and {r["detector"] for r in rows} <= set(dets)
    assert not (out / "pose_quality.json").exists()
    _no_tmp(out)


def test_an_interrupted_maps_keeps_the_written_maps_and_the_same_command_continues(tmp_path):
    """``maps --workers 2`` (DataLoader processes), SIGTERM to the group with the decoding
    workers dying first, once the first F map exists; then the same command again. Before: the
    maps were written non-atomically and a rerun refused ('output file(s) exist; pass
    --overwrite')."""
    import cv2

    from pixer_cv.data.sequences import sample_path

    folder, out = tmp_path / "images", tmp_path / "maps"
    folder.mkdir()
    for src in sorted((sample_path() / "images").iterdir())[:12]:
        shutil.copy(src, folder / src.name)
    args = ["maps", folder, "--out", out, "--batch-size", "1", "--workers", "2"]
    proc = _start(tmp_path, args, ready=lambda err: any(out.glob("*_F.png")))
    rc, err, _ = _stop(tmp_path, proc, "sigterm-group")
    assert rc == 130, err
    done, total, partial = _finished(_one_line(err, "maps"), "images")
    assert 1 <= done < total == 12 and partial == out
    assert _one_line(err, "maps").endswith("; the same command continues")
    written = sorted(p.name[:-len("_F.png")] for p in out.glob("*_F.png"))
    assert len(written) == done
    before = {}
    for stem in written:  # each image's three maps, each whole
        for tag in "PUF":
            path = out / f"{stem}_{tag}.png"
            assert cv2.imread(str(path), cv2.IMREAD_UNCHANGED) is not None, path
            before[path] = path.stat().st_mtime_ns
    _no_tmp(out)
    again = subprocess.run([sys.executable, "-c", CHILD, *map(str, args)], cwd=str(ROOT),
                           env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"continuing: {done} of 12 image(s) already have their maps" in again.stderr
    assert f"wrote P/U/F maps of {12 - done} image(s)" in again.stderr
    assert len(list(out.glob("*_F.png"))) == 12
    assert {p: p.stat().st_mtime_ns for p in before} == before  # the kept maps were not redone


def test_an_interrupted_calibrate_keeps_its_label_checkpoint_and_says_so_in_one_line(tmp_path):
    """``calibrate`` (one process): Ctrl-C once the first label checkpoint exists. Before: exit
    130 with nothing printed under --quiet (a log line otherwise)."""
    from pixer_cv.data.sequences import sample_path
    from pixer_cv.data.utility_labels import load_labels

    out = tmp_path / "cal.pt"
    work = tmp_path / "cal.pt.calib"
    proc = _start(tmp_path, ["calibrate", sample_path(), "--out", out, "--offsets", "2,6",
                             "--max-labelled-frames", "30", "--quiet"],
                  ready=lambda err: any(work.glob("*.partial.npz")))
    rc, err, _ = _stop(tmp_path, proc, "ctrl-c")
    assert rc == 130, err
    line = _one_line(err, "calibrate")
    m = re.fullmatch(r"pixer-cv calibrate: interrupted: kept the labels of (\d+) of (\d+) frames for ORB "
                     r"in (\S+\.partial\.npz); run the same command again to resume", line)
    assert m, line
    (partial,) = work.glob("*.partial.npz")
    assert Path(m.group(3)) == partial and len(load_labels(partial)[0]) == int(m.group(1)) >= 5
    assert not out.exists()
    _no_tmp(work)


SUCCESS = {  # command line (OUT: the output folder), the partial output a stopped run leaves there
    "table": (["table", "sample", "--detectors", "ORB", "--seeds", "1", "--max-frames", "4",
               "--variants", "baseline", "--jobs", "1", "--out", "OUT", "--quiet"], "table.partial.csv"),
    "pose-quality": (["pose-quality", "sample", "--detectors", "ORB", "--seeds", "1", "--frames", "0:3",
                      "--jobs", "1", "--out", "OUT", "--quiet"], "pose_quality.partial.json"),
    "match-quality": (["match-quality", "sample", "--min-baseline", "0.5", "--stride", "12", "--detectors",
                       "ORB", "--jobs", "1", "--out", "OUT", "--quiet"], "match_quality.partial.json"),
    "vo": (["vo", "sample", "--seeds", "1", "--max-frames", "4", "--json", "OUT/vo.json", "--quiet"],
           "vo.partial.json"),
}


@pytest.mark.parametrize("command", sorted(SUCCESS))
def test_a_run_that_finishes_removes_the_partial_output_of_an_earlier_stopped_one(tmp_path, command, capsys):
    """Issue #47 item 3.2: before, a stale partial output stayed beside the finished run's."""
    from pixer_cv.cli import main

    argv, name = SUCCESS[command]
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("an earlier interrupted run's\n")
    assert main([a.replace("OUT", str(out)) for a in argv]) == 0, capsys.readouterr().err
    assert not (out / name).exists()
    assert any(p.name.startswith(name.split(".partial")[0]) for p in out.iterdir())  # the finished output
    _no_tmp(out)
