"""Mutation testing with a maintained tool (mutmut 3; issue #41 item 5), one module at a time.

    python scripts/mutation.py                       # every module in scripts/mutation.toml
    python scripts/mutation.py pixer_cv/twin.py      # some of them
    python scripts/mutation.py --jobs 2 --out results/mutation

For each module the checkout (tracked and untracked-but-not-ignored files) is copied to a
temporary folder, a ``setup.cfg`` ``[mutmut]`` section names the module and its own tests
(``scripts/mutation.toml``), and ``mutmut run`` mutates it (mutmut generates the mutants: no
hand-written list) and runs, for each mutant, the selected tests that cover the mutated
function. ``results/mutation/<module>.md`` gets the counts (killed / survived / no tests /
timeout), the diff of every survivor (timeouts — mutants that make the tests hang — count as caught, and
are listed by number), and for each survivor explained in
``results/mutation/equivalent.toml`` (matched by module, mutant name *and* the mutated line, so
an explanation goes stale when the code changes) why it cannot be killed. ``summary.md`` has one
line a module. The score is (killed + timeout) / (mutants − explained equivalents); the target
is ≥ 90 %.

Ctrl-C or SIGTERM stops the running mutmut (its whole process group) within seconds; the
modules already finished keep their reports. Not part of CI: minutes a module on 2 cores.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "scripts" / "mutation.toml"
SCORED = {"killed": "killed", "survived": "survived", "no tests": "no tests", "timeout": "timeout",
          "suspicious": "timeout", "segfault": "killed", "caught by type check": "killed"}


@dataclass
class Report:
    module: str
    counts: Dict[str, int] = field(default_factory=dict)
    survivors: Dict[str, str] = field(default_factory=dict)  # name -> diff
    explained: Dict[str, str] = field(default_factory=dict)  # name -> reason
    seconds: float = 0.0

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def score(self) -> float:
        """(killed + timeout) / (mutants − explained equivalents): a mutant that makes the tests
        hang is caught too (CI's time limit ends it); timeouts are counted apart in the report."""
        explained_timeouts = 0  # explanations are for survivors and no-tests only
        denom = self.total - len(self.explained) + explained_timeouts
        caught = self.counts.get("killed", 0) + self.counts.get("timeout", 0)
        return caught / denom if denom else 1.0


def mutated_line(diff: str) -> str:
    """The added lines of a mutant's diff, stripped and joined (what an explanation is tied to)."""
    return " | ".join(ln[1:].strip() for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++"))


def _changed(diff: str) -> Tuple[str, str]:
    """(removed, added) lines of a one-line mutant's diff, whitespace removed."""
    rem = "".join(ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---"))
    add = "".join(ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++"))
    return re.sub(r"\s+", "", rem), re.sub(r"\s+", "", add)


def _same_but(removed: str, added: str, pairs: Sequence[Tuple[str, str]]) -> bool:
    """Whether ``added`` is ``removed`` with one occurrence of some ``a`` written as ``b``."""
    for a, b in pairs:
        start = removed.find(a)
        while start >= 0:
            if removed[:start] + b + removed[start + len(a):] == added:
                return True
            start = removed.find(a, start + 1)
    return False


EQUIVALENCE_RULES: Dict[str, Tuple[Callable[[str, str], bool], str]] = {
    "float-literal-case": (
        lambda r, a: _same_but(r, a, [('float("nan")', 'float("NAN")'), ('float("inf")', 'float("INF")')]),
        'float() parses "NAN" / "INF" as nan / inf: the same value'),
    "reshape-negative": (
        lambda r, a: _same_but(r, a, [("reshape(-1)", "reshape(-2)"), ("reshape(-1,", "reshape(-2,"),
                                      (",-1)", ",-2)")]) and "reshape(" in a,
        "numpy reads any negative size in reshape as the one unknown dimension: -2 is -1"),
    "float64-dtype-dropped": (
        lambda r, a: _same_but(r, a, [(",np.float64)", ",None)"), (",np.float64)", ",)"),
                                      (".astype(np.float64)", ".astype(None)"),
                                      ("dtype=np.float64)", "dtype=None)"), (",dtype=np.float64)", ",)")]),
        "np.asarray(x, None) keeps x's dtype: the package passes float64 arrays here (pose errors, "
        "poses, counts computed in float64), and integer input gives the same values through the "
        "float arithmetic that follows; only float32 input would round differently"),
    "sort-kind-case": (
        lambda r, a: _same_but(r, a, [('kind="stable"', 'kind="STABLE"')]),
        "numpy matches the sort kind case-insensitively: 'STABLE' is 'stable'"),
    "arange-default-int": (
        lambda r, a: _same_but(r, a, [("np.arange(m,dtype=np.int64)", "np.arange(m,dtype=None)"),
                                      ("np.arange(m,dtype=np.int64)", "np.arange(m,)")]),
        "np.arange's default integer is int64 on the 64-bit Linux and macOS builds the package supports"),
}
"""Classes of mutants that cannot change a result, each with its reason (applied to survivors
only, by the exact form of the change: anything else must be killed or explained one by one)."""


def equivalence_class(diff: str) -> Optional[str]:
    removed, added = _changed(diff)
    for name, (rule, _) in EQUIVALENCE_RULES.items():
        if rule(removed, added):
            return name
    return None


def load_equivalents(path: Path) -> Dict[str, Dict[str, dict]]:
    if not path.is_file():
        return {}
    out: Dict[str, Dict[str, dict]] = {}
    for e in tomllib.loads(path.read_text()).get("equivalent", []):
        out.setdefault(e["module"], {})[e["mutant"]] = e
    return out


def copy_checkout(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = ROOT / rel
        if src.is_file() and not rel.startswith(("results/", "mutants/")):
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def run_module(module: str, tests: List[str], jobs: int, equivalents: Dict[str, dict],
               mutmut: List[str], log) -> Report:
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="pixer_mutmut_") as tmp:
        work = Path(tmp)
        copy_checkout(work)
        (work / "setup.cfg").write_text(
            "[mutmut]\nsource_paths=pixer_cv/\n"
            f"only_mutate={module}\nalso_copy=adapters/\n    README.md\n    docs/\n    scripts/\n"
            "pytest_add_cli_args_test_selection=" + "\n    ".join(tests) + "\n"
            "pytest_add_cli_args=-p no:cacheprovider -q -x\n")
        env = {**os.environ, "PIXER_TEST_THREADS": "1"}
        env.pop("PYTHONPATH", None)
        _run(mutmut + ["run", "--max-children", str(jobs)], work, env, log)
        listing = subprocess.run(mutmut + ["results", "--all", "true"], cwd=work, env=env,
                                 capture_output=True, text=True, check=True).stdout
        rep = Report(module)
        for line in listing.splitlines():
            name, _, status = line.strip().rpartition(": ")
            if not name:
                continue
            kind = SCORED.get(status, status)
            rep.counts[kind] = rep.counts.get(kind, 0) + 1
            if kind in ("survived", "no tests"):
                diff = subprocess.run(mutmut + ["show", name], cwd=work, env=env, capture_output=True,
                                      text=True).stdout
                rep.survivors[name] = diff
                known = equivalents.get(name)
                cls = equivalence_class(diff)
                if known is not None and known.get("line") == mutated_line(diff):
                    rep.explained[name] = known["reason"]
                elif cls is not None:
                    rep.explained[name] = f"[{cls}] {EQUIVALENCE_RULES[cls][1]}"
    rep.seconds = time.time() - t0
    return rep


def _run(argv: List[str], cwd: Path, env: Dict[str, str], log) -> None:
    """Run ``argv`` in its own process group; on Ctrl-C / SIGTERM end the whole group."""
    proc = subprocess.Popen(argv, cwd=cwd, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate()
    except BaseException:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(3)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise
    if proc.returncode not in (0, 1):  # mutmut exits 1 when mutants survive? keep going, log it
        log(f"mutmut exited {proc.returncode}: {err.strip().splitlines()[-1:] if err else ''}")


def write_report(rep: Report, out: Path) -> Path:
    name = rep.module.replace("/", "__").removesuffix(".py") + ".md"
    counts = ", ".join(f"{k} {v}" for k, v in sorted(rep.counts.items()))
    lines = [f"# mutmut: {rep.module}", "",
             f"Command: `python scripts/mutation.py {rep.module}` ({rep.seconds:.0f} s).", "",
             f"- mutants: {rep.total} ({counts})",
             f"- survivors explained as equivalent: {len(rep.explained)}",
             f"- score (killed + timeout) / (mutants − equivalent): **{100 * rep.score:.1f} %**", ""]
    unexplained = [n for n in rep.survivors if n not in rep.explained]
    if rep.explained:
        lines += ["## Equivalent survivors", ""]
        for n in rep.explained:
            lines += [f"- `{n}`: {rep.explained[n]}", f"  `{mutated_line(rep.survivors[n])}`"]
        lines.append("")
    if unexplained:
        lines += ["## Survivors not explained", ""]
        for n in unexplained:
            lines += ["```diff", rep.survivors[n].strip(), "```", ""]
    path = out / name
    path.write_text("\n".join(lines) + "\n")
    return path


def write_summary(out: Path) -> None:
    rows = ["# mutmut summary", "", "| module | mutants | killed | survived | no tests | timeout | "
            "equivalent | score |", "|---|---|---|---|---|---|---|---|"]
    for md in sorted(out.glob("*.md")):
        if md.name == "summary.md":
            continue
        text = md.read_text().splitlines()
        rows.append("| " + text[0].removeprefix("# mutmut: ") + " | " + _cells(text) + " |")
    (out / "summary.md").write_text("\n".join(rows) + "\n")


def _cells(lines: List[str]) -> str:
    head = next(ln for ln in lines if ln.startswith("- mutants:"))
    total = int(re.search(r"mutants: (\d+)", head).group(1))
    get = lambda k: int(m.group(1)) if (m := re.search(rf"{k} (\d+)", head)) else 0  # noqa: E731
    eq = int(next(ln for ln in lines if ln.startswith("- survivors explained")).rsplit(" ", 1)[1])
    score = next(ln for ln in lines if ln.startswith("- score")).rsplit("**", 2)[1]
    return " | ".join(str(v) for v in (total, get("killed"), get("survived"), get("no tests"), get("timeout"), eq)) + f" | {score}"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help="modules from scripts/mutation.toml (default: all)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "results" / "mutation"))
    args = ap.parse_args(argv)
    config = tomllib.loads(CONFIG.read_text())["modules"]
    modules = args.modules or list(config)
    missing = [t for m in modules if m in config for t in config[m]["tests"] if not (ROOT / t).is_file()]
    if missing:
        print(f"mutation.py: tests named in scripts/mutation.toml do not exist: {', '.join(missing)}", file=sys.stderr)
        return 2
    unknown = [m for m in modules if m not in config]
    if unknown:
        print(f"mutation.py: not in scripts/mutation.toml: {', '.join(unknown)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    equivalents = load_equivalents(out / "equivalent.toml")
    mutmut = [sys.executable, "-m", "mutmut"]
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    done = failed = 0
    try:
        for module in modules:
            rep = run_module(module, config[module]["tests"], args.jobs, equivalents.get(module, {}), mutmut, log)
            if rep.total and not rep.counts.get("killed"):
                print(f"mutation.py: {module}: no mutant killed — the tests did not run (see mutmut's output); "
                      "no report written", file=sys.stderr)
                failed += 1
                continue
            path = write_report(rep, out)
            done += 1
            print(f"{module}: {rep.total} mutants, {100 * rep.score:.1f} % killed "
                  f"({len(rep.survivors) - len(rep.explained)} unexplained survivors) -> {path}", flush=True)
    except KeyboardInterrupt:
        print(f"mutation.py: interrupted after {done} of {len(modules)} modules; finished reports in {out}",
              file=sys.stderr)
        write_summary(out)
        return 130
    write_summary(out)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
