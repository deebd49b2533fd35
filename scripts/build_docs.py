"""Refresh the generated tables in README.md and docs/*.md: every ``<!-- include: PATH -->`` … ``<!-- /include -->``
block is replaced by the current content of PATH (relative to the repo root; a result file
written by the command that the surrounding text names). First the summaries computed from
result files (``scripts/readme_summary.py``: the README's claim and table) are rewritten.

    python scripts/build_docs.py [--check]     # --check: exit 1 when a docs page is stale
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MISSING: list = []
BLOCK = re.compile(r"(<!-- include: (?P<path>[^ ]+) -->\n)(?P<body>.*?)(<!-- /include -->)", re.S)


def refresh(text: str) -> str:
    def repl(m: re.Match) -> str:
        src = ROOT / m.group("path")
        if not src.is_file():
            MISSING.append(m.group("path"))
            return m.group(0)  # left as it is until its command has run
        return m.group(1) + src.read_text(encoding="utf-8").rstrip() + "\n" + m.group(4)

    return BLOCK.sub(repl, text)


def write_generated(check: bool) -> list:
    """(Re)write the files of ``readme_summary.generated()``; the names of those that changed."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from readme_summary import generated
    finally:
        sys.path.pop(0)
    changed = []
    for rel, make in generated(ROOT).items():
        path, text = ROOT / rel, make() + "\n"
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            changed.append(rel)
            if not check:
                path.write_text(text, encoding="utf-8")
    return changed


def main(argv: list) -> int:
    stale = write_generated("--check" in argv)
    for page in [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md")):
        old = page.read_text(encoding="utf-8")
        new = refresh(old)
        if new != old:
            stale.append(page.name)
            if "--check" not in argv:
                page.write_text(new, encoding="utf-8")
    print(("stale: " if "--check" in argv else "refreshed: ") + (", ".join(stale) or "none"))
    if MISSING:
        print("not yet generated (run their commands): " + ", ".join(sorted(set(MISSING))))
    return 1 if stale and "--check" in argv else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
