"""Where the evaluation's tasks run (issue #37): the local process pool, or a Ray cluster.

``pixer-cv table``, ``match-quality`` and ``pose-quality`` submit the same tasks (one per
sequence × detector, each reading its sequence by path) to an executor named by
``--executor``:

* ``local`` — :func:`pixer_cv.eval.table.process_pool` (spawned workers, one inference thread);
* ``ray`` / ``ray:ADDRESS`` — ``ray.util.multiprocessing.Pool`` on a local Ray instance or the
  cluster at ADDRESS (``ray:auto`` = the one ``ray start`` made; ``ray:ray://HOST:10001`` = a
  remote head). Needs ``pip install 'pixer_cv[cluster]'``; never imported otherwise.

Both give :class:`Future`-like handles with ``result()``; :func:`as_completed` yields them as
they finish (progress bars), results are collected in task order, so the outputs are the same.
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Any, Callable, Dict, Iterable, Iterator, List, Optional, Tuple

from ..registry import Registry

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
    return name, (address or None)


class _LocalPool:
    def __init__(self, jobs: int) -> None:
        from .table import process_pool

        self.pool = process_pool(jobs)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.pool.submit(fn, *args)

    def close(self) -> None:
        self.pool.shutdown()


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
            raise ImportError("--executor ray needs Ray: pip install 'pixer_cv[cluster]'") from exc
        from .table import worker_init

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
    """An executor (``submit(fn, *args)`` → a future with ``result()``) for ``--executor spec``."""
    name, address = parse_executor(spec)
    if int(jobs) < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    executor = EXECUTORS.get(name)(int(jobs), address)
    try:
        yield executor
    finally:
        executor.close()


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
              progress: Optional[Callable[[int], Any]] = None) -> List[Any]:
    """``fn(*task)`` for every task: in this process when ``jobs`` is 1 and the executor is local,
    else on the executor; ``progress(k)`` as the k-th task finishes; results in task order."""
    name, _ = parse_executor(spec)
    if name == "local" and int(jobs) == 1:
        out = []
        for k, t in enumerate(tasks):
            out.append(fn(*t))
            if progress is not None:
                progress(k)
        return out
    with open_executor(spec, jobs) as executor:
        futures = {executor.submit(fn, *t): k for k, t in enumerate(tasks)}
        done: Dict[int, Any] = {}
        for f in as_completed(list(futures)):
            done[futures[f]] = f.result()
            if progress is not None:
                progress(futures[f])
    return [done[k] for k in range(len(tasks))]
