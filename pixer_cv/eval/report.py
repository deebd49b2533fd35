"""Small reporting helpers shared by the tables, sweeps and CLIs: medians over seeds and
Markdown tables; atomic file writes that a second Ctrl-C does not cut in two."""
from __future__ import annotations

import signal
import statistics
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, List, Mapping, Optional, Sequence, Union


def median(values: Iterable[float]) -> float:
    """Median as float (NaN for no values)."""
    vals = [float(v) for v in values]
    return float(statistics.median(vals)) if vals else float("nan")


def median_of(runs: Iterable[Any], key: str) -> float:
    """Median of ``key`` over runs that are mappings (JSON summaries) or objects (results)."""
    return median(r[key] if isinstance(r, Mapping) else getattr(r, key) for r in runs)


def fmt(value: object) -> str:
    """Numbers as the tables print them: 3 decimals below 100, 1 above; others as str."""
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"
    return str(value)


def md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> List[str]:
    """Lines of a Markdown table (cells through :func:`fmt`)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return lines


@contextmanager
def signals_deferred(signums: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM wait: a Ctrl-C (or ``kill``) that arrives is held,
    and when the block ends the previous handlers come back and each held signal is raised
    again (so a Ctrl-C held here raises ``KeyboardInterrupt`` right after the block; one a
    previous handler ignores stays ignored). For the few statements that must not be cut in
    two: a rename and its cleanup. Nests; does nothing outside the main thread (Python runs
    signal handlers there only, so no ``KeyboardInterrupt`` can land in another thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: List[int] = []

    def hold(signum: int, frame: Any) -> None:
        if signum not in held:
            held.append(signum)

    previous = {}
    try:
        for s in signums:
            previous[s] = signal.signal(s, hold)
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        for s in held:
            signal.raise_signal(s)


def write_bytes_atomic(path: Union[str, Path], data: bytes) -> Path:
    """:func:`write_text_atomic` for bytes (an encoded image, an archive)."""
    return _write_atomic(path, lambda f: f.write(data), "xb", None)


def write_text_atomic(path: Union[str, Path], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file in the same folder and a
    rename (``os.replace``), so a reader never sees it half written and of parallel writers of
    the same file one complete text wins. Missing parent folders are created.

    The temporary file is ``.<name>.<pid>.<random hex>.tmp`` beside ``path``, created
    exclusively: the process id keeps two processes apart, the random part two writers of one
    process (threads, or a write started while another is in flight). It is removed when the
    write fails; ``path`` is then left as it was. Ctrl-C and SIGTERM wait for the write, the
    rename and the cleanup (:func:`signals_deferred`), so a second Ctrl-C while an interrupted
    run writes what it finished never leaves the temporary file behind (issue #47)."""
    return _write_atomic(path, lambda f: f.write(text), "x", "utf-8")


def _write_atomic(path: Union[str, Path], write: Callable[[Any], Any], mode: str,
                  encoding: Optional[str]) -> Path:
    import os
    import uuid

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:16]}.tmp")
    with signals_deferred():
        try:
            with open(tmp, mode, encoding=encoding) as f:
                write(f)
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
    return path
