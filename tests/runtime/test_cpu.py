"""The CPU's int8-relevant instruction sets as text and as a benchmark file name (issue #42)."""
from __future__ import annotations

import pytest

from pixer_cv.runtime import cpu


@pytest.mark.parametrize("summary,slug", [
    ("x86_64: avx512_vnni avx512bw avx2", "x86_64-avx512_vnni-avx512bw-avx2"),
    ("x86_64: avx2", "x86_64-avx2"),
    ("x86_64: none of avx512_vnni, avx_vnni, amx_int8, avx512bw, avx2", "x86_64-none"),
    ("arm64", "arm64-none"),
])
def test_isa_slug(monkeypatch, summary, slug):
    monkeypatch.setattr(cpu, "isa_summary", lambda: summary)
    assert cpu.isa_slug() == slug


def test_isa_summary_reads_cpuinfo_flags(monkeypatch, tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor : 0\nflags\t\t: fpu sse avx2 avx512bw avx512_vnni\nflags : ignored\n")
    real = cpu.Path

    monkeypatch.setattr(cpu, "Path", lambda p: real(info) if p == "/proc/cpuinfo" else real(p))
    monkeypatch.setattr(cpu.platform, "machine", lambda: "x86_64")
    assert cpu.isa_summary() == "x86_64: avx512_vnni avx512bw avx2"
    info.write_text("flags : fpu sse\n")
    assert cpu.isa_summary() == "x86_64: none of avx512_vnni, avx_vnni, amx_int8, avx512bw, avx2"
