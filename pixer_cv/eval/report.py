"""Small reporting helpers shared by the tables, sweeps and CLIs: medians over seeds and
Markdown tables."""
from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any, Iterable, List, Mapping, Sequence, Union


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


def write_text_atomic(path: Union[str, Path], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file in the same folder and a
    rename (``os.replace``), so a reader never sees it half written and of parallel writers of
    the same file one complete text wins. Missing parent folders are created.

    The temporary file is ``.<name>.<pid>.<random hex>.tmp`` beside ``path``, created
    exclusively: the process id keeps two processes apart, the random part two writers of one
    process (threads, or a write started while another is in flight). It is removed when the
    write fails; ``path`` is then left as it was."""
    import os
    import uuid

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:16]}.tmp")
    try:
        with open(tmp, "x", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path
