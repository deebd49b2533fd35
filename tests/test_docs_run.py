"""Docs that run (issue #47 item 6): every fenced block of README.md and docs/*.md is run or checked.

* ```python blocks run as written, each in a fresh interpreter from an empty working directory.
  What a block needs that a user would have (``my_rig.pt``, a training sequence, a training run's
  weights) it names in an HTML comment directly above it, and the test makes a small stand-in from
  the bundled sample (:data:`STAND_INS`)::

      <!-- docs-test: needs PATH (why) -->            a stand-in from STAND_INS
      <!-- docs-test: needs PATH made by the block above -->   the file the previous block wrote
      <!-- docs-test: prints TEXT -->                 its standard output, stripped, is TEXT
      <!-- docs-test: slow -->                        it runs in the slow suite (-m slow)
      <!-- docs-test: skip REASON -->                 not run (cannot run here: a GPU, HPatches)

* ```bash blocks: every command is checked (the ``pixer-cv`` subcommand and every flag written exist
  in ``pixer-cv SUB --help``, the required options are given, a value of a flag with choices is one
  of them; a script named exists and a Python script defines every flag written) and then either
  run with the small settings of :data:`RUNS` (keyed by the command's start) or listed in
  :data:`NOT_RUN` with the reason. A command in neither fails.
* plain ``` blocks are the "Command line" synopses: every line is ``pixer-cv SUB ...`` and is checked
  as above (``[--a|--b]``, ``--x A|B`` and ``{a,b}`` forms included).
* inline ```pixer-cv ...```, ```python SCRIPT ...``` and ```bash SCRIPT``` spans in the prose are checked
  the same way (no required-option check: the prose quotes fragments).
* no flag that was removed (hidden from ``--help``) is named anywhere in the docs.

Commands run from a temporary directory as ``python -m pixer_cv`` with PYTHONPATH = this checkout.
"""
from __future__ import annotations

import glob
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SAMPLE = ROOT / "pixer_cv" / "samples" / "kitti00_sample"
SHIPPED_PT = ROOT / "pixer_cv" / "weights" / "lite_default.pt"
FAST_TIMEOUT, SLOW_TIMEOUT = 300, 1200


# ----------------------------------------------------------------------------- the blocks

NOTE = re.compile(r"^\s*<!--\s*docs-test:\s*(?P<body>.*?)\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})\s*(?P<lang>[^\s`]*)\s*$")
LANGS = {"python": "python", "bash": "bash", "": "plain"}


@dataclass
class Block:
    page: str          # path relative to the checkout root
    line: int          # line of the opening fence (1-based)
    lang: str          # python | bash | plain
    text: str
    notes: list[str] = field(default_factory=list)   # the docs-test comments directly above

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}:{self.lang}"

    def note(self, keyword: str) -> list[str]:
        """The arguments of every note starting with ``keyword``."""
        return [n[len(keyword):].strip() for n in self.notes if n.split(" ", 1)[0] == keyword]


@dataclass
class Page:
    blocks: list[Block]
    prose: str                 # the page with every fenced block blanked (line numbers kept)
    errors: list[str]          # orphan or malformed notes, unknown languages, open fences


def parse_page(path: Path) -> Page:
    rel = path.relative_to(ROOT).as_posix()
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, errors, prose = [], [], list(lines)
    used_notes = set()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start, fence = i, m["fence"]
        end = next((j for j in range(i + 1, len(lines))
                    if lines[j].strip().startswith(fence) and not lines[j].strip().strip(fence[0])), None)
        if end is None:
            errors.append(f"{rel}:{start + 1}: fence never closed")
            break
        notes, k = [], start - 1
        while k >= 0 and NOTE.match(lines[k]):
            notes.insert(0, NOTE.match(lines[k])["body"])
            used_notes.add(k)
            k -= 1
        lang = LANGS.get(m["lang"].lower())
        if lang is None:
            errors.append(f"{rel}:{start + 1}: ```{m['lang']}: only python, bash and plain blocks are "
                          "handled by tests/test_docs_run.py")
        else:
            indent = len(m["indent"])
            body = "\n".join(t[indent:] if t[:indent].isspace() else t for t in lines[start + 1:end])
            blocks.append(Block(rel, start + 1, lang, body, notes))
        for j in range(start, end + 1):
            prose[j] = ""
        i = end + 1
    for k, text in enumerate(lines):
        if NOTE.match(text) and k not in used_notes:
            errors.append(f"{rel}:{k + 1}: a docs-test note must stand directly above a fenced block")
    for b in blocks:
        for n in b.notes:
            word, _, arg = n.partition(" ")
            if word not in ("slow", "skip", "needs", "prints"):
                errors.append(f"{b.id}: unknown docs-test note {n!r} (slow, skip R, needs P, prints T)")
            elif word in ("skip", "needs", "prints") and not arg.strip():
                errors.append(f"{b.id}: 'docs-test: {word}' needs an argument")
            elif word == "skip" and b.lang != "python":
                errors.append(f"{b.id}: skip is for python blocks; commands go in RUNS / NOT_RUN")
    return Page(blocks, "\n".join(prose), errors)


PARSED = {p.relative_to(ROOT).as_posix(): parse_page(p) for p in PAGES}
BLOCKS = [b for page in PARSED.values() for b in page.blocks]


# ----------------------------------------------------------------------------- the commands

@dataclass
class Command:
    block: Block
    tokens: list[str]            # as written, the program first

    @property
    def program(self) -> str:    # `.venv/bin/pixer-cv` and `pixer-cv` are the same program
        p = self.tokens[0]
        return p.removeprefix(".venv/bin/")

    @property
    def key(self) -> str:
        return " ".join([self.program, *self.tokens[1:]])

    def __str__(self) -> str:
        return f"{self.block.id}: {' '.join(self.tokens)}"


SHELL_OPERATORS = {"|", "||", ";", ">", ">>", "<", "&"}


def commands_in(block: Block) -> list[Command]:
    """The commands of a bash block: continuation lines joined, comments dropped, ``&&`` split."""
    out, pending = [], ""
    for raw in block.text.splitlines():
        if raw.rstrip().endswith("\\"):
            pending += raw.rstrip()[:-1] + " "
            continue
        tokens = shlex.split(pending + raw, comments=True)
        pending = ""
        current: list[str] = []
        for t in tokens + ["&&"]:
            if t == "&&":
                if current:
                    out.append(Command(block, current))
                current = []
            else:
                current.append(t)
    return out


def inline_spans(page: str) -> list[tuple[str, str]]:
    """(where, text) of the prose's inline code spans that are commands."""
    prose = PARSED[page].prose
    found = []
    for m in re.finditer(r"(?<!`)`([^`]+)`(?!`)", prose):
        text = " ".join(m[1].split())
        line = prose.count("\n", 0, m.start()) + 1
        for part in text.split(" && "):
            program = part.split(" ", 1)[0]
            program = program.removeprefix(".venv/bin/")
            if program in ("pixer-cv", "python", "bash") and " " in part:
                found.append((f"{page}:{line}", part))
    return found


# ----------------------------------------------------------------------------- how commands run

@dataclass(frozen=True)
class Run:
    """How a documented command is run here: ``set`` replaces the value of a flag it writes,
    ``add`` appends flags (each must exist in the command's --help); ``needs`` are the stand-ins
    made first (:data:`STAND_INS`); ``expect`` the files the doc says it writes."""
    set: tuple[tuple[str, str], ...] = ()
    add: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    expect: tuple[str, ...] = ()
    slow: bool = False


# keyed by the command's start (`.venv/bin/` dropped); the first matching key wins
RUNS: dict[str, Run] = {
    # README quick start: the demo as written (~30 s on an idle 2-core CPU; slower here)
    "pixer-cv demo": Run(expect=("pixer_demo/table.md",), slow=True),
    # README / calibration.md: a folder of 20 sample frames, 3 training steps, 5 labelled frames
    "pixer-cv calibrate my_footage/ --out my_rig.pt": Run(
        add=("--steps", "3", "--max-labelled-frames", "5", "--quiet"), needs=("my_footage/",),
        expect=("my_rig.pt", "my_rig.pt.json"), slow=True),
    # evaluation.md: both sequences stood in for by the sample's first 8 frames, ORB, one seed
    "pixer-cv pose-quality ../shared/data/kitti_00_first200 ../shared/data/vamr_checkerboard_desk": Run(
        set=(("--detectors", "ORB"), ("--seeds", "1")), add=("--jobs", "1", "--quiet"),
        needs=("../shared/data/kitti_00_first200", "../shared/data/vamr_checkerboard_desk"),
        expect=("runs/pq/pose_quality.json", "runs/pq/pose_quality.md"), slow=True),
    # evaluation.md HPatches: a stand-in archive (two sequences made from a sample frame)
    "tar xzf hpatches-sequences-release.tar.gz": Run(needs=("hpatches-sequences-release.tar.gz",),
                                                     expect=("hpatches-sequences-release/v_sample/H_1_2",),
                                                     slow=True),
    "pixer-cv hpatches hpatches-sequences-release --detectors": Run(
        set=(("--jobs", "1"),), add=("--quiet",), expect=("runs/hp/hpatches.json",), slow=True),
    "pixer-cv hpatches hpatches-sequences-release --sequences": Run(
        add=("--quiet",), expect=("runs/hp_quick/hpatches.md",), slow=True),
    # evaluation.md evo: on trajectories `pixer-cv vo sample --save-trajectories DIR` wrote
    "evo_ape kitti DIR/": Run(needs=("DIR/",), slow=True),
    "evo_rpe kitti DIR/": Run(needs=("DIR/",), slow=True),
    "evo_traj kitti DIR/": Run(needs=("DIR/",), slow=True),
}

# checked, not run
NOT_RUN: dict[str, str] = {
    "bash scripts/setup.sh": "creates .venv: downloads and installs torch, OpenCV (minutes, network)",
    "pytest": "the whole test suite (what CI runs)",
    "pip install": "installs an optional extra from the network",
    "ray start": "starts a Ray cluster node (ray is an optional extra, not installed here)",
    "pixer-cv table /data/kitti/sequences/": "the 11 full KITTI sequences on a Ray cluster",
}


# ----------------------------------------------------------------------------- stand-ins

def _sample_subset(dest: Path, n: int, layout: bool = True) -> None:
    """The bundled sample's first ``n`` frames: the project's layout (images/, poses, calib,
    timestamps) or, with ``layout=False``, a bare folder of images."""
    images = sorted((SAMPLE / "images").glob("*.png"))[:n]
    target = dest / "images" if layout else dest
    target.mkdir(parents=True)
    for img in images:
        shutil.copyfile(img, target / img.name)
    if layout:
        shutil.copyfile(SAMPLE / "calib.txt", dest / "calib.txt")
        for name in ("poses.txt", "timestamps.txt"):
            rows = (SAMPLE / name).read_text().splitlines()[:n]
            (dest / name).write_text("\n".join(rows) + "\n")


HPATCHES_STAND_IN = r"""
import sys, tarfile, tempfile
from pathlib import Path
import cv2, numpy as np
img = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)[100:260, 500:740]   # 240 x 160 of KITTI 00 frame 0
h, w = img.shape
warps = {2: np.array([[1.0, 0, 6], [0, 1, -4], [0, 0, 1]]),
         3: np.array([[0.98, 0.03, 5.0], [-0.02, 1.01, 2.0], [1e-4, -5e-5, 1.0]])}
with tempfile.TemporaryDirectory() as tmp:
    root = Path(tmp) / "hpatches-sequences-release"
    for name in ("v_sample", "i_sample"):
        seq = root / name
        seq.mkdir(parents=True)
        cv2.imwrite(str(seq / "1.ppm"), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        for k, H in warps.items():
            if name.startswith("v_"):
                out = cv2.warpPerspective(img, H, (w, h))
            else:  # illumination: the same view, darker and flatter
                H = np.eye(3)
                out = np.clip(img * (1 - 0.15 * k) + 10 * k, 0, 255).astype(np.uint8)
            cv2.imwrite(str(seq / f"{k}.ppm"), cv2.cvtColor(out, cv2.COLOR_GRAY2BGR))
            np.savetxt(seq / f"H_1_{k}", H)
    with tarfile.open(sys.argv[2], "w:gz") as tar:
        tar.add(root, arcname=root.name)
"""


def _hpatches_archive(cwd: Path) -> None:
    _run([sys.executable, "-c", HPATCHES_STAND_IN, str(SAMPLE / "images" / "000000.png"),
          "hpatches-sequences-release.tar.gz"], cwd, "the HPatches stand-in", FAST_TIMEOUT)


def _trajectories(cwd: Path) -> None:
    _run(["pixer-cv", "vo", "sample", "--policy", "pixer", "--max-frames", "5", "--seeds", "1",
          "--quiet", "--save-trajectories", "DIR"], cwd, "the trajectories for evo", SLOW_TIMEOUT)


def _copy_shipped_weights(cwd: Path) -> None:
    (cwd / "runs" / "x").mkdir(parents=True)
    shutil.copyfile(SHIPPED_PT, cwd / "runs" / "x" / "pixer_weights.pt")


# what a user would have, made from the bundled sample; paths relative to the working directory
def _sequence(path: str, n: int) -> Callable[[Path], None]:
    return lambda cwd: _sample_subset(cwd / path, n)


STAND_INS: dict[str, Callable[[Path], None]] = {
    "my_footage/": lambda cwd: _sample_subset(cwd / "my_footage", 20, layout=False),
    "../shared/data/kitti_06_first51": _sequence("../shared/data/kitti_06_first51", 10),
    "../shared/data/kitti_00_first200": _sequence("../shared/data/kitti_00_first200", 8),
    "../shared/data/vamr_checkerboard_desk": _sequence("../shared/data/vamr_checkerboard_desk", 8),
    "runs/x/pixer_weights.pt": _copy_shipped_weights,
    "hpatches-sequences-release.tar.gz": _hpatches_archive,
    "DIR/": _trajectories,
}


# ----------------------------------------------------------------------------- --help, parsed

@dataclass
class SubHelp:
    flags: set
    choices: dict[str, set]
    required: set
    usage: str


HELP_DUMP = r"""
import argparse, contextlib, io, json, re, sys
from pixer_cv.cli import build_parser, main
def text(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main(argv)
        except SystemExit:
            pass
    return buf.getvalue()
top = text(["--help"])
subs = re.search(r"\{([\w,-]+)\}", top)[1].split(",")
hidden = sorted({o for a in build_parser()._subparsers._group_actions[0].choices.values()
                 for b in a._actions if b.help == argparse.SUPPRESS for o in b.option_strings})
json.dump({"subs": {s: text([s, "--help"]) for s in subs}, "hidden": hidden}, sys.stdout)
"""


def parse_help(text: str) -> SubHelp:
    usage = text.split("\n\n", 1)[0]
    flags, choices = set(), {}
    for line in text.splitlines():
        m = re.match(r"^  (-\S.*?)(?:\s{2,}|$)", line)
        if not m:
            continue
        invocation = m[1]
        names = re.findall(r"(?<![\w-])--[a-z0-9][\w-]*", invocation)
        flags |= set(names)
        c = re.search(r"\{([^}]*)\}", invocation)
        for n in names:
            if c:
                choices[n] = set(c[1].split(","))
    required, depth = set(), 0
    for tok in re.findall(r"\[|\]|[^\s\[\]]+", usage):
        depth += {"[": 1, "]": -1}.get(tok, 0)
        if depth == 0 and tok.startswith("--"):
            required.add(tok)
    return SubHelp(flags, choices, required, usage)


@pytest.fixture(scope="session")
def cli_help() -> tuple[dict[str, SubHelp], list[str]]:
    out = subprocess.run([sys.executable, "-c", HELP_DUMP], capture_output=True, text=True,
                         env=_env(), cwd=ROOT, timeout=FAST_TIMEOUT, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    data = json.loads(out.stdout)
    return {s: parse_help(t) for s, t in data["subs"].items()}, data["hidden"]


FLAG = re.compile(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*)(?:[ =](?![-\[|])([^\s\[\]]+))?")


def check_cli(args: str, helps: dict[str, SubHelp], *, required: bool = True,
              braces: bool = False) -> list[str]:
    """What is wrong with ``pixer-cv ARGS`` as written in a doc (empty: nothing)."""
    sub, _, rest = args.strip().partition(" ")
    if re.fullmatch(r"[A-Z_]+", sub):          # `pixer-cv COMMAND --help`: any subcommand
        return [f"{flag} is not an option of every subcommand" for flag, _ in FLAG.findall(rest)
                if not all(flag in h.flags for h in helps.values())]
    if sub not in helps:
        return [f"'{sub}' is not a pixer-cv subcommand (they are: {', '.join(helps)})"]
    h, problems = helps[sub], []
    written = set()
    for flag, value in FLAG.findall(rest):
        written.add(flag)
        if flag not in h.flags:
            problems.append(f"pixer-cv {sub} has no {flag} (pixer-cv {sub} --help)")
        elif flag in h.choices and value:
            bad = [v for v in value.split("|") if v not in h.choices[flag] and not v.isupper()]
            if bad:
                problems.append(f"pixer-cv {sub} {flag}: {bad} not in {sorted(h.choices[flag])}")
    if required:
        problems += [f"pixer-cv {sub} requires {f}, not written" for f in sorted(h.required - written)]
    if braces:
        problems += [f"pixer-cv {sub}: {{{c}}} is not in its usage"
                     for c in re.findall(r"\{([^}]*)\}", rest) if "{" + c + "}" not in h.usage]
    return problems


@cache
def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _extra(name: str) -> list[str]:
    return _pyproject()["project"]["optional-dependencies"].get(name, [])


def _declared(extra: str, package: str) -> list[str]:
    ok = any(re.match(re.escape(package) + r"\b", req) for req in _extra(extra))
    return [] if ok else [f"{package} is not in the [{extra}] extra of pyproject.toml"]


def check_script(program: str, args: Sequence[str]) -> list[str]:
    """`python SCRIPT ...` / `bash SCRIPT ...`: the script exists (or is a retired one, in the
    commit docs/results.md names); a Python script defines every flag written (as a string
    literal: argparse's add_argument); a bash script knows every part named."""
    if not args:
        return [f"{program} with no script"]
    if program == "python" and args[0] == "-m":
        module = ROOT / args[1].replace(".", "/")
        return [] if module.with_suffix(".py").exists() or (module / "__main__.py").exists() else [
            f"no module {args[1]} in the checkout"]
    script = ROOT / args[0]
    if script.is_file():
        source = script.read_text(encoding="utf-8")
    else:
        source = retired_source(args[0])
        if source is None:
            return [(f"{args[0]} does not exist (nor is it a retired script kept in the commit "
                     "that docs/results.md's 'Retired experiments' names)")]
        if not source:        # not a git checkout: its row in the table is all there is
            return []
    if program == "bash":     # a named part (`run_tables.sh table1`) is one the script knows
        return [f"{args[0]} knows no {a}" for a in args[1:]
                if re.fullmatch(r"[a-z][a-z0-9_]*", a) and a not in source]
    flags = re.findall(r"(?<![\w-])--[a-z0-9][\w-]*", " ".join(args[1:]))
    return [f"{args[0]} defines no {f}" for f in flags if f'"{f}"' not in source and f"'{f}'" not in source]


@cache
def retired_scripts() -> dict[str, list[str]]:
    """``experiments/NAME`` -> the commits its row of results.md's 'Retired experiments' names."""
    text = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    table = text.split("## Retired experiments", 1)[1]
    out: dict[str, list[str]] = {}
    for row in table.splitlines():
        if row.startswith("| `"):
            commits = re.findall(r"\b[0-9a-f]{7,40}\b", row)
            for name in re.findall(r"`([\w.-]+\.(?:py|sh))`", row.split("|")[1]):
                out[f"experiments/{name}"] = commits
    return out


def retired_source(path: str) -> str | None:
    """The text of a retired script from a commit its row names ("" outside a git checkout, where
    the row is all there is to check); None if no row or no named commit holds it."""
    if path not in retired_scripts():
        return None
    for commit in retired_scripts()[path]:
        try:
            out = subprocess.run(["git", "show", f"{commit}:{path}"], cwd=ROOT, capture_output=True,
                                 text=True, timeout=60, check=False)
        except FileNotFoundError:
            return ""
        if out.returncode == 0:
            return out.stdout
        if "not a git repository" in out.stderr:
            return ""
    return None


def check_command(cmd: Command, helps: dict[str, SubHelp]) -> list[str]:
    p, args = cmd.program, cmd.tokens[1:]
    operators = sorted(SHELL_OPERATORS.intersection(cmd.tokens))
    if operators:
        return [f"shell syntax {operators}: only `&&` and `\\` are handled by tests/test_docs_run.py"]
    if p == "pixer-cv":
        return check_cli(" ".join(args), helps)
    if p in ("python", "bash"):
        return check_script(p, args)
    if p == "pytest":
        marks = [args[i + 1] for i, a in enumerate(args[:-1]) if a == "-m"]
        declared = " ".join(_pyproject()["tool"]["pytest"]["ini_options"].get("markers", []))
        return _declared("dev", "pytest") + [f"marker {m} not declared" for m in marks if m not in declared]
    if p == "pip":
        problems = []
        for a in args[1:]:
            m = re.fullmatch(r"pixer_cv\[([\w,-]+)\]", a)
            extras = _pyproject()["project"]["optional-dependencies"]
            if m:
                problems += [f"no extra [{e}] in pyproject.toml" for e in m[1].split(",") if e not in extras]
        return problems
    if p == "ray":
        return _declared("cluster", "ray")
    if p.startswith("evo_"):
        return _declared("dev", "evo")
    if p == "tar":
        return []          # unpacks a download: run on the stand-in archive (RUNS)
    return [f"unknown program {p}: teach tests/test_docs_run.py how to check it"]


def how(cmd: Command) -> tuple[str, object]:
    """("run", Run) or ("not run", reason) or ("unhandled", None)."""
    for key, run in RUNS.items():
        if cmd.key.startswith(key):
            return "run", run
    for key, reason in NOT_RUN.items():
        if cmd.key.startswith(key):
            return "not run", reason
    return "unhandled", None


# ----------------------------------------------------------------------------- running

def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env["MPLBACKEND"] = "Agg"
    return env


def _argv(tokens: Sequence[str], cwd: Path) -> list[str]:
    program = tokens[0].removeprefix(".venv/bin/")
    rest: list[str] = []
    for t in tokens[1:]:       # the shell's globbing (evo_traj kitti DIR/seq/*.kitti)
        rest += (sorted(glob.glob(t, root_dir=cwd)) or [t]) if any(c in t for c in "*?") else [t]
    if program == "pixer-cv":
        return [sys.executable, "-m", "pixer_cv", *rest]
    if program == "python":
        return [sys.executable, *rest]
    if program.startswith("evo_"):
        exe = Path(sys.executable).parent / program
        found = str(exe) if exe.exists() else shutil.which(program)
        if found is None:
            pytest.skip(f"{program} not installed (the dev extra)")
        return [found, *rest]
    return [program, *rest]


def _run(tokens: Sequence[str], cwd: Path, what: str, timeout: int) -> subprocess.CompletedProcess:
    argv = _argv(tokens, cwd)
    out = subprocess.run(argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout,
                         check=False)
    assert out.returncode == 0, (f"{what}: exit {out.returncode}\n$ {' '.join(argv)}\n"
                                 f"--- stdout\n{out.stdout[-3000:]}\n--- stderr\n{out.stderr[-3000:]}")
    return out


def substituted(cmd: Command, run: Run, helps: dict[str, SubHelp]) -> list[str]:
    tokens = list(cmd.tokens)
    for flag, value in run.set:
        assert flag in tokens, f"{cmd}: RUNS sets {flag}, which the doc does not write"
        tokens[tokens.index(flag) + 1] = value
    tokens += run.add
    if cmd.program == "pixer-cv":   # the small settings must be real options too
        problems = check_cli(" ".join(tokens[1:]), helps)
        assert not problems, f"{cmd}: RUNS settings: {problems}"
    return tokens


def make(needs: Sequence[str], cwd: Path, block: Block, done: Callable[[Block], Path]) -> None:
    for need in needs:
        path, _, why = need.partition(" ")
        if why.startswith("made by the block above"):
            above = [b for b in BLOCKS if b.page == block.page and b.line < block.line]
            assert above, f"{block.id}: no block above"
            source = done(above[-1]) / path
            assert source.exists(), f"{block.id}: {above[-1].id} did not write {path}"
            (cwd / path).parent.mkdir(parents=True, exist_ok=True)
            (shutil.copytree if source.is_dir() else shutil.copyfile)(source, cwd / path)
        elif path in STAND_INS:
            if not (cwd / path).exists():
                STAND_INS[path](cwd)
        else:
            raise AssertionError(f"{block.id}: no stand-in for {path!r} (STAND_INS: {sorted(STAND_INS)})")


@pytest.fixture(scope="session")
def run_block(tmp_path_factory, request) -> Callable[[Block], Path]:
    """Runs a block once per session (a later block may need what it wrote); returns its cwd.
    Bash blocks that run the same commands (README and calibration.md's calibrate) run once."""
    done: dict[str, Path] = {}

    def key(block: Block) -> str:
        if block.lang == "python":
            return block.id
        return repr([(c.key, how(c)[1]) for c in commands_in(block) if how(c)[0] == "run"])

    def go(block: Block) -> Path:
        if key(block) in done:
            return done[key(block)]
        cwd = tmp_path_factory.mktemp(re.sub(r"\W+", "_", block.id)) / "work"
        cwd.mkdir()
        timeout = SLOW_TIMEOUT if "slow" in block.notes or _slow_commands(block) else FAST_TIMEOUT
        if block.lang == "python":
            make(block.note("needs"), cwd, block, go)
            script = cwd.parent / "block.py"
            script.write_text(block.text + "\n", encoding="utf-8")
            out = _run(["python", str(script)], cwd, block.id, timeout)
            for expected in block.note("prints"):
                assert out.stdout.strip() == expected, f"{block.id} printed {out.stdout.strip()!r}"
        else:
            helps = request.getfixturevalue("cli_help")[0]
            for cmd in commands_in(block):
                kind, run = how(cmd)
                if kind != "run":
                    continue
                make(run.needs, cwd, block, go)
                _run(substituted(cmd, run, helps), cwd, str(cmd), timeout)
                for path in run.expect:
                    assert (cwd / path).exists(), f"{cmd}: the doc says it writes {path}; it did not"
        done[key(block)] = cwd
        return cwd

    return go


def _slow_commands(block: Block) -> bool:
    return block.lang == "bash" and any(
        how(c)[0] == "run" and how(c)[1].slow for c in commands_in(block))


def _param(block: Block):
    slow = "slow" in block.notes or _slow_commands(block)
    return pytest.param(block, id=block.id, marks=[pytest.mark.slow] if slow else [])


# ----------------------------------------------------------------------------- the tests

def test_every_block_is_covered(cli_help):
    """Every block is run, or checked, or annotated with a reason; the notes are well formed."""
    errors = [e for page in PARSED.values() for e in page.errors]
    report, skipped = [], []
    for b in BLOCKS:
        if b.lang == "python":
            if b.note("skip"):
                skipped.append(f"{b.id}: {b.note('skip')[0]}")
                report.append(f"{b.id}: skipped: {b.note('skip')[0]}")
            else:
                report.append(f"{b.id}: run{' (slow)' if 'slow' in b.notes else ''}")
        elif b.lang == "bash":
            cmds = commands_in(b)
            if not cmds:
                errors.append(f"{b.id}: a bash block with no command")
            for c in cmds:
                kind, detail = how(c)
                if kind == "unhandled":
                    errors.append(f"{c}: neither in RUNS nor in NOT_RUN of tests/test_docs_run.py")
                else:
                    slow = " (slow)" if kind == "run" and detail.slow else ""
                    why = f": {detail}" if kind == "not run" else ""
                    report.append(f"{c}: checked, {kind}{slow}{why}")
        else:
            report.append(f"{b.id}: synopsis, {len(b.text.splitlines())} lines checked")
    print("\n".join(report))
    if skipped:
        warnings.warn("docs blocks not run (docs-test: skip): " + "; ".join(skipped))
    assert not errors, "\n".join(errors)
    assert {b.lang for b in BLOCKS} == {"python", "bash", "plain"}    # the parser found all kinds


@pytest.mark.parametrize("block", [_param(b) for b in BLOCKS if b.lang == "python"])
def test_python_block_runs(block, run_block):
    if block.note("skip"):
        pytest.skip(f"docs-test: skip {block.note('skip')[0]}")
    run_block(block)


@pytest.mark.parametrize("block", [pytest.param(b, id=b.id) for b in BLOCKS if b.lang == "bash"])
def test_bash_block_is_true(block, cli_help):
    """Every command's program, script, subcommand and flags exist, as written."""
    problems = [f"{c}: {p}" for c in commands_in(block) for p in check_command(c, cli_help[0])]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("block", [_param(b) for b in BLOCKS if b.lang == "bash"
                                   and any(how(c)[0] == "run" for c in commands_in(b))])
def test_bash_block_runs(block, run_block):
    run_block(block)


@pytest.mark.parametrize("block", [pytest.param(b, id=b.id) for b in BLOCKS if b.lang == "plain"])
def test_synopsis_is_true(block, cli_help):
    """Every line of a "Command line" synopsis is a real subcommand with real flags, required
    options written and choices as --help lists them."""
    problems = []
    for n, line in enumerate(block.text.splitlines(), start=block.line + 1):
        text = re.split(r"\s#\s", line, maxsplit=1)[0].strip()
        if not text:
            continue
        if not text.startswith("pixer-cv "):
            problems.append(f"{block.page}:{n}: not a pixer-cv synopsis line (give the block a language)")
            continue
        problems += [f"{block.page}:{n}: {p}"
                     for p in check_cli(text[len("pixer-cv "):], cli_help[0], braces=True)]
    assert not problems, "\n".join(problems)


def test_synopses_list_every_subcommand(cli_help):
    """Each "Command line" synopsis (README.md, docs/api.md) lists every subcommand."""
    for b in BLOCKS:
        if b.lang == "plain":
            listed = {t.split()[1] for t in b.text.splitlines() if t.startswith("pixer-cv ")}
            assert listed == set(cli_help[0]), f"{b.id}: missing {sorted(set(cli_help[0]) - listed)}"


@pytest.mark.parametrize("page", sorted(PARSED))
def test_inline_commands_are_true(page, cli_help):
    problems = []
    for where, text in inline_spans(page):
        tokens = text.split()
        cmd = Command(Block(page, 0, "bash", text), tokens)
        if cmd.program == "pixer-cv":
            problems += [f"{where}: `{text}`: {p}" for p in check_cli(" ".join(tokens[1:]), cli_help[0],
                                                                      required=False)]
        else:
            problems += [f"{where}: `{text}`: {p}" for p in check_script(cmd.program, tokens[1:])]
    assert not problems, "\n".join(problems)


def test_no_removed_flag_is_documented(cli_help):
    """Flags kept only to refuse them (hidden from --help, e.g. vo's old --pixer / --no-pixer)
    appear nowhere in the docs, prose included."""
    hidden = cli_help[1]
    assert "--no-pixer" in hidden            # the check below looks at something
    found = [f"{p.relative_to(ROOT)}:{n}: {flag}" for p in PAGES
             for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
             for flag in hidden if re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", line)]
    assert not found, "\n".join(found)


# ----------------------------------------------------------------------------- the checker itself

HELP_FIXTURE = """usage: pixer-cv vo [-h] [--bare] [--estimator {ransac,usac}] --out OUT
                   [--matcher {ratio,crosscheck}] seq_dir

options:
  -h, --help            show this help message and exit
  --bare                bare
  --estimator {ransac,usac}
                        estimator
  --out OUT             out
  --matcher {ratio,crosscheck}
"""


def test_the_checker_finds_drift():
    """The checker on a hand-written --help: what it must accept and what it must refuse."""
    helps = {"vo": parse_help(HELP_FIXTURE)}
    assert helps["vo"].required == {"--out"}
    assert helps["vo"].choices["--estimator"] == {"ransac", "usac"}
    ok = "vo SEQ_DIR [--bare|--estimator ransac|usac] [--matcher ratio --out DIR]"
    assert check_cli(ok, helps, braces=True) == []
    assert check_cli("vo sample --no-pixer --out D", helps) == [
        "pixer-cv vo has no --no-pixer (pixer-cv vo --help)"]
    assert check_cli("vo sample --estimator prosac --out D", helps) == [
        "pixer-cv vo --estimator: ['prosac'] not in ['ransac', 'usac']"]
    assert check_cli("vo sample", helps) == ["pixer-cv vo requires --out, not written"]
    assert check_cli("vo sample", helps, required=False) == []
    assert check_cli("vi sample", helps)[0].startswith("'vi' is not a pixer-cv subcommand")
    assert check_cli("vo {a,b} --out D", helps, braces=True) == ["pixer-cv vo: {a,b} is not in its usage"]
    block = Block("x.md", 1, "bash", "a --x 1 \\\n  --y 2   # note\nb && c --z\n")
    assert [c.tokens for c in commands_in(block)] == [["a", "--x", "1", "--y", "2"], ["b"], ["c", "--z"]]
