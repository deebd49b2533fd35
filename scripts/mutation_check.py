"""Plant known bugs one at a time in a copy of the source tree and check that the default suite
catches each (the "harden the tests" list of the simplify-and-harden issue).

    python scripts/mutation_check.py [--keep]       # ~2 min; prints one line per planted bug

Each mutation names the file, the exact text replaced and the tests expected to fail; the tests
run from the copy with ``python -m pytest`` (the copy's source tree is imported).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MUTATIONS = [
    ("mask mode passes only the user mask", "pixer_cv/wrapper.py",
     'MODES.register("mask", Mode(lambda user, feat: feat if user is None else cv2.bitwise_and(user, feat)))',
     'MODES.register("mask", Mode(lambda user, feat: user))',
     "tests/test_hardening.py::test_mask_mode_refills_a_capped_detector_inside_f"),
    ("filter mode ignores F", "pixer_cv/wrapper.py",
     "return result, user if keeps_all else self._keep_mask(user, feat)",
     "return result, user",
     "tests/test_hardening.py::test_explicit_examples_never_escape_f"),
    ("spread cells keyed by x only", "pixer_cv/policies.py",
     "cells = cy * 1_000_003 + cx", "cells = cx",
     "tests/test_hardening.py::test_spread_select_exact_picks"),
    ("spread round ordered by cell id", "pixer_cv/policies.py",
     "pick = np.lexsort((np.arange(m), rank))", "pick = np.lexsort((cells, rank))",
     "tests/test_hardening.py::test_spread_select_exact_picks"),
    ("spread tie-break inverted", "pixer_cv/policies.py",
     "tb = np.zeros(m) if tiebreak is None else -np.asarray(tiebreak, np.float64)",
     "tb = np.zeros(m) if tiebreak is None else np.asarray(tiebreak, np.float64)",
     "tests/test_hardening.py::test_spread_select_exact_picks"),
    ("VO scale from frame k-1, not the reference", "pixer_cv/eval/vo.py",
     "scale = float(np.linalg.norm(self.centres[k] - self.centres[self.ref]))",
     "scale = float(np.linalg.norm(self.centres[k] - self.centres[k - 1]))",
     "tests/eval/test_vo.py::test_scale_after_a_skipped_frame_comes_from_the_reference"),
    ("pixel rule floor(x) instead of floor(x + 0.5)", "pixer_cv/runtime/preprocess.py",
     "cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, shape[1] - 1).astype(np.intp)",
     "cols = np.clip(np.floor(pts[:, 0]), 0, shape[1] - 1).astype(np.intp)",
     "tests/test_hardening.py::test_pixel_rule_values "
     "tests/test_hardening.py::test_filter_keeps_exactly_the_keypoints_inside_f_by_the_rule"),
    ("pixel rule round-half-even", "pixer_cv/runtime/preprocess.py",
     "cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, shape[1] - 1).astype(np.intp)",
     "cols = np.clip(np.round(pts[:, 0]), 0, shape[1] - 1).astype(np.intp)",
     "tests/test_hardening.py::test_pixel_rule_values"),
    ("replay checks the shape only", "pixer_cv/eval/replay.py",
     "        if image_key(image) != call.key:",
     "        if False:",
     "tests/eval/test_replay.py::test_replay_checks_frame_content_not_just_shape"),
    ("featureness order ignored", "pixer_cv/eval/matching.py",
     '    if order == "featureness" and len(qi):',
     '    if False:',
     "tests/eval/test_matching.py tests/eval/test_vo.py::test_orders_and_prosac_on_real_frames"),
    ("inverted pose composition", "pixer_cv/eval/vo.py",
     "    return np.asarray(T_wc_ref, dtype=np.float64) @ T\n",
     "    return np.asarray(T_wc_ref, dtype=np.float64) @ np.linalg.inv(T)\n",
     "tests/cli/test_vo_cli.py::test_vo_sample_json"),
    ("--control ignored by pixer-cv vo", "pixer_cv/cli/vo.py",
     "    control = parse_control(args.control)\n",
     "    control = parse_control(args.control) and None\n",
     "tests/cli/test_vo_cli.py::test_vo_control_and_plot_message"),
    ("veto drops the highest S", "pixer_cv/policies.py",
     "key = -featureness_score(prob_at, unc_at) if by == \"score\" else np.asarray(unc_at)",
     "key = featureness_score(prob_at, unc_at) if by == \"score\" else np.asarray(unc_at)",
     "tests/test_hardening.py::test_veto_and_cell_veto_exact"),
]


def main(argv: list) -> int:
    work = Path(tempfile.mkdtemp(prefix="pixer_mut_"))
    ignore = shutil.ignore_patterns(".git", ".venv*", "build", "results", "runs", "*.egg-info",
                                    "__pycache__", ".pytest_cache", ".benchmarks", "pixer_demo")
    failures = 0
    for name, rel, old, new, tests in MUTATIONS:
        tree = work / "tree"
        if tree.exists():
            shutil.rmtree(tree)
        shutil.copytree(ROOT, tree, ignore=ignore)
        (tree / "results").mkdir()
        target = tree / rel
        text = target.read_text(encoding="utf-8")
        if old not in text:
            print(f"STALE    {name}: the text to replace is no longer in {rel}")
            failures += 1
            continue
        target.write_text(text.replace(old, new, 1), encoding="utf-8")
        res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                              *tests.split()], cwd=tree, capture_output=True, text=True)
        caught = res.returncode == 1 and " failed" in res.stdout
        failures += not caught
        print(f"{'caught' if caught else 'MISSED':8s} {name}  ({tests})")
    if "--keep" not in argv:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
