"""Where the evaluation's tasks run (issue #37): the local process pool, or a Ray cluster.

``pixer-cv table``, ``match-quality`` and ``pose-quality`` submit the same tasks (one per
sequence × detector, each reading its sequence by path) to an executor named by
``--executor``:

* ``local`` — :func:`process_pool` (spawned workers, one inference thread each);
* ``ray`` / ``ray:ADDRESS`` — ``ray.util.multiprocessing.Pool`` on a local Ray instance or the
  cluster at ADDRESS (``ray:auto`` = the one ``ray start`` made; ``ray:ray://HOST:10001`` = a
  remote head). Needs ``pip install 'pixer_cv[cluster]'``; never imported otherwise.

Both give :class:`Future`-like handles with ``result()``; :func:`as_completed` yields them as
they finish (progress bars), results are collected in task order, so the outputs are the same.

Stopping (issue #41). Ctrl-C (SIGINT to the process group) and SIGTERM take one path: the
workers ignore SIGINT (the parent decides), :func:`interrupt_on_sigterm` turns SIGTERM into
``KeyboardInterrupt`` in the parent, and :func:`run_tasks` then cancels what has not started,
terminates the workers (no orphan: the pool's processes are ended and joined, a Ray pool is
terminated and a Ray instance it started is shut down) and raises :class:`Interrupted`, which
carries the results that finished. Commands write those as partial output and exit 130.
SIGTERM to the whole process group (systemd, Slurm) may end the workers before the parent
hears of it: a pool broken by workers that SIGTERM, SIGINT or SIGHUP ended is that same
interruption, not an error (issue #47).

A task that raises (issue #47) does not stop the others: the rest run, and :func:`run_tasks`
then raises :class:`TaskFailed` with the finished results and, per failed task, its name and
error; commands write the partial output and exit 1 with one line naming the task. A worker
that died otherwise (SIGKILL from the out-of-memory killer, a crash) breaks the pool: the
unfinished tasks fail with :class:`WorkerDied`.
"""
from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Dict, Iterable, Iterator, List, Optional, Tuple, Union

from ..registry import Registry

if TYPE_CHECKING:  # annotations only
    from concurrent.futures import ProcessPoolExecutor

EXECUTORS: Registry[Callable[..., Any]] = Registry("executor")


def parse_executor(text: Optional[str]) -> Tuple[str, Optional[str]]:
    """``"local"`` → ("local", None); ``"ray"`` → ("ray", None); ``"ray:ADDRESS"`` → ("ray", ADDRESS)."""
    name, sep, address = (text or "local").strip().partition(":")
    name = name.lower()
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {text!r}; choose from {', '.join(EXECUTORS.names())} "
                         "(e.g. local, ray, ray:auto, ray:ray://HOST:10001)")
    if name == "local" and sep:
        raise ValueError("the local executor takes no address")
    if sep and not address:
        raise ValueError(f"executor {text!r}: give an address after 'ray:' or none at all")
    if name == "ray":
        from ..extras import needs

        needs("ray", "--executor ray")
    return name, (address or None)


class Stopped(Exception):
    """A run that ended before every task finished: ``done`` maps task index → result for the
    tasks that finished, ``total`` is the number of tasks, ``unit`` names them (tasks, seeds,
    images); ``partial`` is where the command wrote the finished results."""

    def __init__(self, done: Dict[int, Any], total: int, partial: Optional[str] = None,
                 unit: str = "tasks", note: Optional[str] = None) -> None:
        super().__init__()
        self.done = done
        self.total = int(total)
        self.partial = partial
        self.unit = unit
        self.note = note

    def kept(self) -> str:
        """``3 of 10 tasks finished; partial output in PATH`` (or ``no partial output``), then
        the ``note`` (e.g. how to continue)."""
        where = f"; partial output in {self.partial}" if self.partial else "; no partial output"
        note = f"; {self.note}" if self.note else ""
        return f"{len(self.done)} of {self.total} {self.unit} finished{where}{note}"

    def __str__(self) -> str:
        return self.kept()


class Interrupted(Stopped):
    """A run stopped by Ctrl-C or SIGTERM (see :class:`Stopped`)."""


class TaskFailed(Stopped):
    """Tasks that raised: ``failures`` lists (task name, exception) in task order; the other
    tasks ran (see :class:`Stopped` for ``done``)."""

    def __init__(self, done: Dict[int, Any], total: int, failures: List[Tuple[str, BaseException]],
                 partial: Optional[str] = None, unit: str = "tasks") -> None:
        super().__init__(done, total, partial, unit)
        self.failures = list(failures)

    def __str__(self) -> str:
        name, exc = self.failures[0]
        more = ""
        if len(self.failures) > 1:
            others = [n for n, _ in self.failures[1:]]
            more = (f"; {len(others)} more failed: {', '.join(others[:3])}"
                    f"{', ...' if len(others) > 3 else ''}")
        return f"{name} failed: {error_line(exc)}{more}; {self.kept()}"


class WorkerDied(RuntimeError):
    """A worker process of the pool ended abruptly (not by a stop signal) while tasks were
    unfinished."""


def error_line(exc: BaseException) -> str:
    """``Type: first line of the message`` (the type alone when the message is empty)."""
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
"""Signals that ask a process to stop (a worker ended by one was stopped, it did not fail)."""


def _exit_text(code: int) -> str:
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name}" + (", e.g. by the out-of-memory killer" if -code == signal.SIGKILL else "")
    return f"exit code {code}"


def write_partial(path: Union[str, Path], results: Any) -> str:
    """Write a stopped run's finished ``results`` (JSON-able) to ``path`` atomically;
    returns the path as text (for :attr:`Stopped.partial`)."""
    import json

    from .report import write_text_atomic

    return str(write_text_atomic(Path(path), json.dumps(results) + "\n"))


def drop_partial(path: Union[str, Path]) -> None:
    """Remove an earlier stopped run's partial output (a run that finished replaces it: a stale
    partial never survives a later success)."""
    Path(path).unlink(missing_ok=True)


def worker_init() -> None:
    """Pool initialiser: one inference thread per worker (no oversubscription), and SIGINT
    ignored — Ctrl-C reaches the whole process group; the parent stops the workers."""
    import os

    from ..runtime.threads import set_threads

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["OMP_NUM_THREADS"] = "1"  # for torch imported later in this worker
    set_threads(1)


def process_pool(jobs: int) -> "ProcessPoolExecutor":
    """The evaluation's one process pool: ``spawn`` workers (no forked torch / onnxruntime
    thread state), initialised by :func:`worker_init`."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=int(jobs), mp_context=mp.get_context("spawn"),
                               initializer=worker_init)


def stop_pool(pool: "ProcessPoolExecutor", timeout_s: float = 3.0) -> None:
    """Cancel what has not started and end ``pool``'s workers now (terminate, then kill what
    is still alive after ``timeout_s``); returns when every worker is gone (joined, so reaped).

    The workers are those of the pool's process table (pid → process). ``shutdown`` drops the
    pool's reference to it (CPython sets ``pool._processes = None``), so the table itself is
    held from before the shutdown and read again after it: a worker that a submit from another
    thread started between the first read and the shutdown is in it and is ended too; after
    the shutdown no submit can start one. Then the pool's manager thread is joined (it ends
    once the workers are gone), so nothing of the pool is left for the interpreter's exit.
    """
    manager = getattr(pool, "_executor_manager_thread", None)  # shutdown drops it too
    table = getattr(pool, "_processes", None)
    table = {} if table is None else table  # the dict object, not a copy: it outlives shutdown
    seen: Dict[int, Any] = {}

    def new_workers() -> List[Any]:
        fresh = [p for p in list(table.values()) if p.pid not in seen]
        seen.update({p.pid: p for p in fresh})
        return fresh

    workers = new_workers()
    pool.shutdown(wait=False, cancel_futures=True)
    while True:
        workers += new_workers()
        if not workers:
            break
        for p in workers:
            if p.is_alive():
                p.terminate()
        deadline = time.monotonic() + timeout_s
        for p in workers:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join()  # SIGKILL cannot be ignored: this returns
        workers = []
    if manager is not None and manager is not threading.current_thread():
        manager.join(timeout_s)


class _LocalPool:
    def __init__(self, jobs: int) -> None:
        self.pool = process_pool(jobs)
        table = getattr(self.pool, "_processes", None)  # pid -> worker; outlives shutdown
        self._workers = {} if table is None else table

    def broken(self, exc: BaseException) -> Optional[List[int]]:
        """The exit codes of the pool's workers (after ending the rest) when ``exc`` says the
        pool broke (a worker ended abruptly), else None."""
        from concurrent.futures.process import BrokenProcessPool

        if not isinstance(exc, BrokenProcessPool):
            return None
        self.stop()
        codes = [p.exitcode for p in list(self._workers.values())]
        if exc.__cause__ is not None:  # the pool broke on a result it could not read, not a death
            codes.append(1)
        return [int(c) for c in codes if c]

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.pool.submit(fn, *args)

    def close(self) -> None:
        self.pool.shutdown()

    def stop(self) -> None:
        stop_pool(self.pool)


class _RayFuture:
    """A ``concurrent.futures``-like handle on a Ray ``AsyncResult``."""

    def __init__(self, handle: Any) -> None:
        self.handle = handle

    def done(self) -> bool:
        return bool(self.handle.ready())

    def result(self) -> Any:
        return self.handle.get()


class _RayPool:
    def __init__(self, jobs: int, address: Optional[str]) -> None:
        try:
            import ray
            from ray.util.multiprocessing import Pool
        except ImportError as exc:
            from ..extras import install_command

            raise ImportError(f"--executor ray needs Ray: {install_command('cluster')}") from exc
        self._started = False
        if address is not None and not _reachable(address):
            raise ValueError(f"could not reach a Ray cluster at {address}: nothing answers there "
                             "(start one with `ray start --head`, or give its address)")
        try:
            if not ray.is_initialized():
                kwargs: Dict[str, Any] = {"log_to_driver": False, "include_dashboard": False}
                if address is None:
                    kwargs["num_cpus"] = int(jobs)
                ray.init(address=address, **kwargs)
                self._started = True
            self.pool = Pool(processes=int(jobs), initializer=worker_init)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ValueError(f"could not reach a Ray cluster at {address or 'a new local instance'}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None

    def submit(self, fn: Callable[..., Any], *args: Any) -> _RayFuture:
        return _RayFuture(self.pool.apply_async(fn, args))

    def close(self) -> None:
        import ray

        self.pool.close()
        self.pool.join()
        if self._started:
            ray.shutdown()

    def stop(self) -> None:
        import ray

        self.pool.terminate()
        if self._started:
            ray.shutdown()

    def broken(self, exc: BaseException) -> Optional[List[int]]:
        return None  # a Ray task's error is the task's


def _reachable(address: str, timeout_s: float = 3.0) -> bool:
    """Whether something accepts a TCP connection at ``address`` (``HOST:PORT`` or
    ``ray://HOST:PORT``; ``auto`` and other forms are left to Ray): ``ray.init`` itself retries
    an unreachable address for minutes."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        return True
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s):
            return True
    except OSError:
        return False


EXECUTORS.register("local", lambda jobs, address=None: _LocalPool(jobs))
EXECUTORS.register("ray", lambda jobs, address=None: _RayPool(jobs, address))


@contextmanager
def open_executor(spec: Optional[str], jobs: int) -> Iterator[Any]:
    """An executor (``submit(fn, *args)`` → a future with ``result()``) for ``--executor spec``.
    Leaving the block normally waits for its tasks; leaving it by an exception (Ctrl-C
    included) cancels what has not started and ends the workers; Ctrl-C and SIGTERM wait
    until they are gone (:func:`~pixer_cv.eval.report.signals_deferred`)."""
    name, address = parse_executor(spec)
    if int(jobs) < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    executor = EXECUTORS.get(name)(int(jobs), address)
    try:
        yield executor
    except BaseException:
        from .report import signals_deferred

        with signals_deferred():  # a second Ctrl-C waits until the workers are gone
            executor.stop()
        raise
    executor.close()


_stopping: Optional[List[bool]] = None
"""The innermost :func:`interrupt_on_sigterm`'s state: True once a stop began."""


def mark_stopping() -> None:
    """A stop began without a signal to this process (its workers were stopped): within
    :func:`interrupt_on_sigterm`, SIGINT and SIGTERM are now ignored, as after the first one."""
    if _stopping is not None:
        _stopping[0] = True


@contextmanager
def interrupt_on_sigterm(linger: bool = False) -> Iterator[None]:
    """Within the block, SIGTERM raises ``KeyboardInterrupt`` in the main thread (the Ctrl-C
    path: partial output kept, workers ended), and the first SIGINT or SIGTERM starts the stop:
    later ones are ignored until the block ends, so a second Ctrl-C does not cut short ending
    the workers or writing what finished (the stop takes seconds; Ctrl-\\ or ``kill -9``
    still end the process at once). SIGINT is left alone when it is not Python's default
    handler (ignored, as in a background job of a script, or the caller's own). The previous
    handlers come back afterwards; with ``linger``, after a stop they stay ignored instead (the
    program is about to exit: a Ctrl-C during the interpreter's shutdown then changes neither
    the exit status nor prints a traceback). Does nothing outside the main thread (Python only
    lets it set handlers)."""
    global _stopping
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    stopping = [False]
    outer, _stopping = _stopping, stopping

    def _stop(signum: int, frame: Any) -> None:
        if stopping[0]:
            return  # already stopping
        stopping[0] = True
        raise KeyboardInterrupt(f"signal {signum}")

    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _stop)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _stop)
    try:
        yield
    finally:
        _stopping = outer
        for signum, handler in previous.items():
            if linger and stopping[0]:
                handler = signal.SIG_IGN
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


def as_completed(futures: Iterable[Any], poll_s: float = 0.05) -> Iterator[Any]:
    """The futures as they finish (``concurrent.futures`` ones, or Ray's handles)."""
    pending: List[Any] = list(futures)
    if all(hasattr(f, "add_done_callback") for f in pending):
        from concurrent.futures import as_completed as cf_as_completed

        yield from cf_as_completed(pending)
        return
    while pending:
        done = [f for f in pending if f.done()]
        for f in done:
            pending.remove(f)
            yield f
        if not done:
            time.sleep(poll_s)


def run_tasks(fn: Callable[..., Any], tasks: List[tuple], jobs: int, spec: Optional[str] = None,
              progress: Optional[Callable[[int], Any]] = None,
              order: Optional[List[int]] = None,
              names: Optional[List[str]] = None) -> List[Any]:
    """``fn(*task)`` for every task: in this process when ``jobs`` is 1 and the executor is local,
    else on the executor, submitted in ``order`` (task indices; default: task order);
    ``progress(k)`` as task k finishes; results in task order. ``names``: one per task, for
    the error line of a failed one (e.g. ``"kitti00 ORB"``; default ``"task K"``).

    Raises:
        Interrupted: on Ctrl-C / SIGTERM (see :func:`interrupt_on_sigterm`), or when stop
            signals ended the workers, after the workers are gone; it holds the finished results.
        TaskFailed: after the other tasks ran, when some raised (or a worker died otherwise:
            :class:`WorkerDied`); it holds the finished results and the failures.
    """
    name, _ = parse_executor(spec)
    submit_order = list(range(len(tasks))) if order is None else [int(k) for k in order]
    if sorted(submit_order) != list(range(len(tasks))):
        raise ValueError(f"order must be a permutation of the {len(tasks)} task indices")
    labels = [f"task {k}" for k in range(len(tasks))] if names is None else [str(n) for n in names]
    if len(labels) != len(tasks):
        raise ValueError(f"names: {len(labels)} for {len(tasks)} tasks")
    done: Dict[int, Any] = {}
    failed: Dict[int, BaseException] = {}
    try:
        if name == "local" and int(jobs) == 1:
            for k in submit_order:
                try:
                    result = fn(*tasks[k])
                except Exception as exc:  # the others still run
                    failed[k] = exc
                    continue
                done[k] = result
                if progress is not None:
                    progress(k)
        else:
            with open_executor(spec, jobs) as executor:
                futures = {executor.submit(fn, *tasks[k]): k for k in submit_order}
                for f in as_completed(list(futures)):
                    k = futures[f]
                    try:
                        result = f.result()
                    except Exception as exc:
                        codes = executor.broken(exc)
                        if codes is None:  # the task raised; the others still run
                            failed[k] = exc
                            continue
                        if codes and all(-c in STOP_SIGNALS for c in codes):
                            # SIGTERM to the group reached the workers first: the same stop
                            mark_stopping()  # the parent's own signal, when it comes, is ignored
                            raise KeyboardInterrupt("workers stopped by a signal") from None
                        died = WorkerDied(f"a worker process died ({', '.join(sorted(set(map(_exit_text, codes)))) or 'abruptly'}) "
                                          "while this task was unfinished")
                        failed.update({j: died for j in range(len(tasks)) if j not in done})
                        break
                    done[k] = result
                    if progress is not None:
                        progress(k)
    except KeyboardInterrupt:
        raise Interrupted(done, len(tasks)) from None
    if failed:
        first = failed[min(failed)]
        raise TaskFailed(done, len(tasks), [(labels[k], failed[k]) for k in sorted(failed)]) from first
    return [done[k] for k in range(len(tasks))]
