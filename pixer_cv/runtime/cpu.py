"""What the CPU offers the int8 kernels (for messages and benchmark reports)."""
from __future__ import annotations

import platform
from pathlib import Path

_FLAGS = ("avx512_vnni", "avx_vnni", "amx_int8", "avx512bw", "avx2")


def isa_summary() -> str:
    """e.g. ``"x86_64: avx512_vnni avx512bw avx2"``: which of the int8-relevant instruction
    sets the CPU reports (``/proc/cpuinfo``; the machine type alone elsewhere)."""
    machine = platform.machine() or "unknown"
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return machine
    flags = set()
    for line in text.splitlines():
        if line.startswith(("flags", "Features")):
            flags.update(line.split(":", 1)[1].split())
            break
    have = [f for f in _FLAGS if f in flags]
    return f"{machine}: {' '.join(have) if have else 'none of ' + ', '.join(_FLAGS)}"


def isa_slug() -> str:
    """:func:`isa_summary` as a file name: ``"x86_64-avx512_vnni-avx512bw-avx2"``,
    ``"x86_64-avx2"``; ``"<machine>-none"`` when none of the sets is reported."""
    machine, _, flags = isa_summary().partition(": ")
    names = [] if not flags or flags.startswith("none of") else flags.split()
    return "-".join([machine] + (names or ["none"]))
