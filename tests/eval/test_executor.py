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


def test_parse_executor(monkeypatch):
    from pixer_cv import extras

    monkeypatch.setattr(extras, "missing", lambda m: False)  # the forms, with or without Ray here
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
    from pixer_cv import extras

    monkeypatch.setattr(extras, "missing", lambda m: m == "ray")
    with pytest.raises(ValueError, match=r"--executor ray needs ray, which is not installed: .*\[cluster\]'$"):
        run_tasks(_square, [(1,)], 2, "ray")
    monkeypatch.setattr(extras, "missing", lambda m: False)  # found, but its import fails: the pool says so
    with pytest.raises(ImportError, match=r"--executor ray needs Ray: .*\[cluster\]'$"):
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


def _stop_at_3(x):
    if x == 3:
        raise KeyboardInterrupt
    return x * 10


def test_run_tasks_in_process_interrupt_keeps_what_finished():
    from pixer_cv.eval.executor import Interrupted

    with pytest.raises(Interrupted) as info:
        run_tasks(_stop_at_3, [(k,) for k in range(6)], 1, "local", order=[5, 4, 3, 2, 1, 0])
    assert info.value.done == {5: 50, 4: 40} and info.value.total == 6
    assert str(info.value) == "2 of 6 tasks finished; no partial output"
    info.value.partial = "out/x.json"
    assert str(info.value) == "2 of 6 tasks finished; partial output in out/x.json"


def test_run_tasks_submission_order_keeps_result_order():
    seen = []
    assert run_tasks(_square, [(k,) for k in range(4)], 1, "local", progress=seen.append,
                     order=[2, 0, 3, 1]) == [0, 1, 4, 9]
    assert seen == [2, 0, 3, 1]
    assert run_tasks(_square, [(k,) for k in range(4)], 2, "local", order=[3, 2, 1, 0]) == [0, 1, 4, 9]
    for bad in ([0, 1, 2], [0, 1, 2, 2], [0, 1, 2, 4]):
        with pytest.raises(ValueError, match="permutation of the 4 task indices"):
            run_tasks(_square, [(k,) for k in range(4)], 1, "local", order=bad)


def test_write_partial_is_atomic_json(tmp_path):
    import json

    from pixer_cv.eval.executor import write_partial

    path = write_partial(tmp_path / "a" / "p.json", {"ORB": [1, 2.5]})
    assert path == str(tmp_path / "a" / "p.json")
    assert json.loads((tmp_path / "a" / "p.json").read_text()) == {"ORB": [1, 2.5]}
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["p.json"]


def test_sigterm_becomes_keyboard_interrupt_and_the_handler_comes_back():
    import os
    import signal

    from pixer_cv.eval.executor import interrupt_on_sigterm

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with interrupt_on_sigterm():
            os.kill(os.getpid(), signal.SIGTERM)
            import time

            time.sleep(5)  # the signal arrives during this
    assert signal.getsignal(signal.SIGTERM) is before


def test_worker_init_ignores_sigint_in_the_worker():
    import signal

    from pixer_cv.eval.executor import worker_init

    old_int = signal.getsignal(signal.SIGINT)
    try:
        worker_init()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old_int)
        from pixer_cv.runtime.threads import set_threads

        set_threads(1)


def test_stop_pool_ends_busy_workers():
    import time

    from pixer_cv.eval.executor import process_pool, stop_pool

    pool = process_pool(2)
    futures = [pool.submit(time.sleep, 30) for _ in range(5)]
    procs = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(procs) < 2:
        procs = list(pool._processes.values())
        time.sleep(0.1)
    t0 = time.monotonic()
    stop_pool(pool)
    assert time.monotonic() - t0 < 10.0  # not a benchmark: the 30 s sleeps were not waited for
    deadline = time.monotonic() + 10.0
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.1)  # stop_pool joined them; a loaded machine may still be reaping
    assert [p.is_alive() for p in procs] == [False, False]
    assert sum(f.cancelled() for f in futures) >= 2  # those never sent to a worker


def _pid_alive(pid):
    """Whether ``pid`` exists and is not a zombie (/proc; a reaped child has no entry)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def test_stop_pool_ends_a_worker_started_while_the_pool_was_shutting_down(monkeypatch):
    """Issue #47 item 4. A submit from another thread lands between stop_pool's first read of
    the workers and its shutdown — simulated deterministically: the pool's shutdown first
    submits a task and waits until it is queued for a worker, which starts a second worker.
    ``shutdown`` sets ``pool._processes = None``, so a second scan of ``pool._processes`` found
    nothing: stop_pool ended the first worker only and returned with the second sleeping.

    The pool's manager thread terminates the remaining workers once it notices a dead one,
    some time later; the test holds that thread back until the check is done, so what is
    checked is stop_pool's own promise: when it returns, both workers are joined — no pid
    alive, checked at once (nothing timed in the check)."""
    import os
    import signal
    import threading
    import time

    from pixer_cv.eval.executor import process_pool, stop_pool

    pool = process_pool(2)
    table = pool._processes  # the pool's pid → process dict
    first = pool.submit(time.sleep, 300)
    deadline = time.monotonic() + 120  # a loaded 2-core machine: generous
    while not first.running() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert first.running() and len(table) == 1
    manager = pool._executor_manager_thread
    release = threading.Event()
    real_terminate_broken = manager.terminate_broken

    def held_back(cause):
        release.wait(300)
        real_terminate_broken(cause)

    manager.terminate_broken = held_back  # the manager looks it up on the instance when needed
    late = {}
    real_shutdown = pool.shutdown

    def shutdown_after_a_late_submit(*args, **kwargs):
        late["future"] = f = pool.submit(time.sleep, 300)  # no idle worker: a second one starts
        until = time.monotonic() + 120
        while not f.running() and time.monotonic() < until:
            time.sleep(0.05)  # running = in the call queue: shutdown cannot cancel it
        late["pids"] = sorted(table)
        real_shutdown(*args, **kwargs)

    monkeypatch.setattr(pool, "shutdown", shutdown_after_a_late_submit)
    try:
        stop_pool(pool)
        alive = [_pid_alive(p) for p in late["pids"]]
        assert late["future"].running() and len(late["pids"]) == 2
        assert alive == [False, False]
    finally:
        release.set()
        for pid in late.get("pids", []):  # never leave a 300 s sleeper behind a failure
            if _pid_alive(pid):
                os.kill(pid, signal.SIGKILL)
        manager.join(120)


def _fail_at_2(x):
    if x == 2:
        raise ValueError("frame 7 of seq2 could not be decoded\nsecond line")
    return x * 10


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_task_that_raises_lets_the_others_run_and_is_named_in_one_line(jobs):
    """Issue #47 item 3: before, the first task to raise stopped the run and its exception came
    out alone (the finished results were lost, the task unnamed; a non-ValueError was a
    traceback)."""
    from pixer_cv.eval.executor import TaskFailed

    names = [f"seq{k} ORB" for k in range(5)]
    with pytest.raises(TaskFailed) as info:
        run_tasks(_fail_at_2, [(k,) for k in range(5)], jobs, "local", names=names)
    assert info.value.done == {0: 0, 1: 10, 3: 30, 4: 40} and info.value.total == 5
    assert [n for n, _ in info.value.failures] == ["seq2 ORB"]
    assert isinstance(info.value.__cause__, ValueError)
    info.value.partial = "out/table.partial.csv"
    assert str(info.value) == ("seq2 ORB failed: ValueError: frame 7 of seq2 could not be decoded; "
                               "4 of 5 tasks finished; partial output in out/table.partial.csv")


def _kill_own_worker(x, signum):
    import os
    import signal
    import time

    if x == 0:
        os.kill(os.getpid(), signum)
        time.sleep(30)  # SIGTERM / SIGKILL end it here
    elif x > 1:
        time.sleep(30)  # still running when the pool breaks
    return x


def test_workers_ended_by_sigterm_are_an_interruption_not_a_broken_pool():
    """SIGTERM to the process group can end the workers before the parent hears of it; before,
    the pool's BrokenProcessPool came out as a traceback."""
    import signal

    from pixer_cv.eval.executor import Interrupted

    with pytest.raises(Interrupted) as info:
        run_tasks(_kill_own_worker, [(k, signal.SIGTERM) for k in range(4)], 2, "local")
    assert set(info.value.done) <= {1} and info.value.total == 4


def test_a_worker_killed_otherwise_fails_the_unfinished_tasks_with_its_cause():
    import signal

    from pixer_cv.eval.executor import TaskFailed, WorkerDied

    with pytest.raises(TaskFailed) as info:
        run_tasks(_kill_own_worker, [(k, signal.SIGKILL) for k in range(4)], 2, "local",
                  names=["a", "b", "c", "d"])
    failed = [n for n, _ in info.value.failures]
    assert set(failed) | set("abcd"[k] for k in info.value.done) == set("abcd") and "a" in failed
    assert all(isinstance(e, WorkerDied) for _, e in info.value.failures)
    assert "killed by SIGKILL" in str(info.value) and "a worker process died" in str(info.value)
