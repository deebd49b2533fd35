"""``pixer-cv`` command line: one sub-module per command group, each exposing ``register``.

Sub-modules are imported only when the CLI runs (no work at package import).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

# Each module defines ``register(subparsers)`` which adds its sub-commands and sets
# ``func`` on the parsed namespace.
COMMAND_MODULES = (
    "pixer_cv.cli.train",
    "pixer_cv.cli.vo",
    "pixer_cv.cli.export",
    "pixer_cv.cli.maps",
    "pixer_cv.cli.demo",
    "pixer_cv.cli.match_quality",
    "pixer_cv.cli.pose_quality",
    "pixer_cv.cli.hpatches",
    "pixer_cv.cli.calibrate",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pixer-cv", description="PIXER featureness for OpenCV feature pipelines"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a command group not shipped in this build
            if exc.name == name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from ..eval.executor import Interrupted, TaskFailed, interrupt_on_sigterm

    # SIGTERM takes Ctrl-C's path; a second one waits for the stop. Run as the program (no
    # argv: the pixer-cv script, python -m pixer_cv), one during the exit after a stop is ignored.
    try:
        with interrupt_on_sigterm(linger=argv is None):
            rc = args.func(args)
    except (ValueError, TypeError, FileNotFoundError, FileExistsError) as exc:
        print(f"pixer-cv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except TaskFailed as fail:  # the other tasks ran; what finished is in the partial output
        print(f"pixer-cv {args.command}: error: {fail}", file=sys.stderr)
        return 1
    except Interrupted as stop:
        print(f"pixer-cv {args.command}: interrupted: {stop}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"pixer-cv {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
