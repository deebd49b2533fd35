"""Plant realistic one-line bugs, one at a time, in a copy of the source tree and check that the
tests named for each catch it (issue #23: tests that pin exact values).

    python scripts/mutation_check.py                 # every bug; one line each; exit 1 if any is missed
    python scripts/mutation_check.py --list          # the bugs, where each pattern matches now, the tests
    python scripts/mutation_check.py --only NAME     # one bug (NAME as listed; repeatable)
    python scripts/mutation_check.py --keep          # keep the temporary copy
    python scripts/mutation_check.py --no-baseline   # skip the unmutated run of the named tests

Each bug is described so that it survives refactors:

* ``pattern`` — a regular expression searched in every ``pixer_cv/**/*.py`` file (not one pinned
  file: moving code between modules does not stale it). It must match exactly once in the whole
  tree; no match is reported ``STALE``, several ``AMBIGUOUS`` (both count as failures). Patterns
  built with :func:`code` match the given source text with any whitespace between tokens.
* ``replacement`` — an ``re`` template for the match (``\\1`` refers to a group).
* ``tests`` — test *function names*; each is located by grepping ``tests/`` for ``def NAME(``
  (moving a test between files does not stale it; a method of a test class is addressed as
  ``Class::NAME``). A name found nowhere is ``STALE``.

The tree is copied once (without .git, .venv, build, results, caches); for every bug the one
file is rewritten, ``python -m pytest -q -x -p no:cacheprovider <nodeids>`` runs in the copy (the
copy's source is imported; no bytecode is written, so a restored file is never shadowed by a
stale .pyc), and the file is restored. A bug is ``caught`` when pytest reports failed tests.
Before the bugs, the named tests run once unmutated (a test failing there would "catch" every
bug it is named for): a failure there is reported as ``BASELINE`` and ends the run.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "pixer_cv"
TESTS = "tests"
COPY_IGNORE = (".git", ".venv*", "build", "results", "runs", "*.egg-info", "__pycache__",
               ".pytest_cache", ".mypy_cache", ".ruff_cache", ".benchmarks", "pixer_demo")


def code(text: str) -> str:
    """A regex matching ``text`` literally, with any whitespace (incl. none) where it has some."""
    return r"\s*".join(re.escape(tok) for tok in text.split())


@dataclass(frozen=True)
class Mutation:
    name: str
    pattern: str
    replacement: str
    tests: tuple[str, ...]


def M(name: str, pattern: str, replacement: str, *tests: str) -> Mutation:
    return Mutation(name, pattern, replacement, tuple(tests))


MUTATIONS: list[Mutation] = [
    # ------------------------------------------------------------------ wrapper / modes
    M("mask mode passes only the user mask",
      code('MODES.register("mask", Mode(lambda user, feat: feat if user is None else cv2.bitwise_and(user, feat)))'),
      'MODES.register("mask", Mode(lambda user, feat: user))',
      "test_mask_mode_refills_a_capped_detector_inside_f"),
    M("filter mode ignores F",
      r"return (\w+), user if featureness\.keeps_all else self\._keep_mask\(user, featureness\.mask\)",
      r"return \1, user",
      "test_no_keypoint_escapes", "test_explicit_examples_never_escape_f"),
    M("mask mode trusts the detector to honour the mask",
      code("keep, det_mask = self._keep_mask(user, feat), spec.detector_mask(user, feat)"),
      "keep, det_mask = user, spec.detector_mask(user, feat)",
      "test_no_keypoint_escapes", "test_mask_ignoring_detector_descriptors_stay_aligned"),
    M("keypoint policy chooses among candidates outside the user mask",
      code("idx = np.nonzero(ok)[0]"), "idx = np.arange(len(keypoints))",
      "test_no_keypoint_escapes"),
    M("kept descriptors are the first rows, not the kept keypoints' rows",
      code("return kept, np.ascontiguousarray(desc[ok])"),
      "return kept, np.ascontiguousarray(desc[: int(ok.sum())])",
      "test_mask_ignoring_detector_descriptors_stay_aligned"),
    # ------------------------------------------------------------------ pixel rule
    M("pixel rule floor(x) instead of floor(x + 0.5)",
      code("cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, shape[1] - 1).astype(np.intp)"),
      "cols = np.clip(np.floor(pts[:, 0]), 0, shape[1] - 1).astype(np.intp)",
      "test_pixel_rule_values", "test_filter_keeps_exactly_the_keypoints_inside_f_by_the_rule"),
    M("pixel rule round-half-even",
      code("cols = np.clip(np.floor(pts[:, 0] + 0.5), 0, shape[1] - 1).astype(np.intp)"),
      "cols = np.clip(np.round(pts[:, 0]), 0, shape[1] - 1).astype(np.intp)",
      "test_pixel_rule_values"),
    # ------------------------------------------------------------------ policies / selection
    M("spread cells keyed by x only", code("cells = cy * 1_000_003 + cx"), "cells = cx",
      "test_spread_select_exact_picks"),
    M("spread round ordered by cell id",  # the k first by round, then by cell id (not by score)
      code("pick = np.argpartition(rank * m + idx, k - 1)"),
      "pick = np.argpartition(np.lexsort((cells, rank)).argsort(), k - 1)", "test_spread_select_exact_picks"),
    M("spread tie-break inverted",  # (the lexsort form or the two-stable-sorts form)
      r"(?<=else )-(?=np\.asarray\(tiebreak, np\.float64\))|"
      r"(?<=np\.argsort\()-(?=np\.asarray\(tiebreak, np\.float64\))",
      "", "test_spread_select_exact_picks"),
    M("veto drops the highest S", code("worst_first = np.lexsort((resp, bad))"),
      "worst_first = np.lexsort((resp, -bad))",
      "test_spread_veto_exact", "test_spread_veto_count_and_tie_order"),
    M("veto ties drop the stronger response first", code("worst_first = np.lexsort((resp, bad))"),
      "worst_first = np.lexsort((-resp, bad))", "test_spread_veto_count_and_tie_order"),
    M("veto count without the floating-point guard",
      code("int(math.ceil(float(self.veto) * m - 1e-9))"), "int(math.ceil(float(self.veto) * m))",
      "test_spread_veto_count_is_not_inflated_by_rounding"),
    M("keep-fraction target with floor instead of round",
      code("return int(math.floor(float(fraction) * int(n) + 0.5))"),
      "return int(math.floor(float(fraction) * int(n)))",
      "test_spread_target_keep_half_rounds_halves_up"),
    M("keep-fraction target with round-half-even",
      code("return int(math.floor(float(fraction) * int(n) + 0.5))"),
      "return int(round(float(fraction) * int(n)))",
      "test_spread_target_keep_half_rounds_halves_up"),
    M("spread floor ignored", code("return max(k, min(int(self.floor), n_bare))"), "return k",
      "test_spread_target_other_fractions_counts_and_floor"),
    M("spread selection ignores the bare count",
      code("k = min(self.target(m if n_bare is None else n_bare), m)"),
      "k = min(self.target(m), m)",
      "test_spread_select_takes_the_target_of_the_bare_count"),
    M("response control ties: the later keypoint first",
      code('return np.argsort(-resp, kind="stable")[:n]'),
      'return np.argsort(resp, kind="stable")[::-1][:n]',
      "test_select_response_ties_go_to_the_earlier_keypoint"),
    M("control fraction of the candidates, not of the bare count",
      code("n_keep = keep_count(frac, n if n_bare is None else int(n_bare))"),
      "n_keep = keep_count(frac, n)",
      "test_apply_control_counts_of_the_bare_detector"),
    # ------------------------------------------------------------------ over-detection
    M("cap raised with floor instead of ceil",
      code("return int(math.ceil(current * factor)) if self.integer else current * factor"),
      "return int(current * factor) if self.integer else current * factor",
      "test_knob_over_values_at_the_boundaries"),
    M("bare count by response excludes the threshold itself",
      code("int(np.count_nonzero(resp >= original)) if knob.count_by_response"),
      "int(np.count_nonzero(resp > original)) if knob.count_by_response",
      "test_threshold_knob_counts_the_bare_keypoints_by_response"),
    M("deferred descriptors keep the far border column",
      code("(pts[:, 0] < w - b)"), "(pts[:, 0] <= w - b)",
      "test_deferred_keypoints_and_rows_equal_describe_all"),
    M("candidate limit floor(factor · bare)",
      code("limit = int(math.ceil(self.factor * n_bare))"), "limit = int(self.factor * n_bare)",
      "test_threshold_knob_counts_the_bare_keypoints_by_response"),
    M("capped bare count is the cap even when the image has fewer",
      code("n_bare = min(int(original), len(kps))"),
      "n_bare = int(original)",
      "test_cap_knob_bare_count_is_the_cap_or_what_the_image_has"),
    # ------------------------------------------------------------------ VO
    M("VO scale from frame k-1, not the reference",
      code("scale = float(np.linalg.norm(self.centres[k] - self.centres[self.ref]))"),
      "scale = float(np.linalg.norm(self.centres[k] - self.centres[k - 1]))",
      "test_scale_after_a_skipped_frame_comes_from_the_reference"),
    M("inverted pose composition",
      r"return np\.asarray\(T_wc_ref, dtype=np\.float64\) @ T$",
      "return np.asarray(T_wc_ref, dtype=np.float64) @ np.linalg.inv(T)",
      "test_compose_pose_closed_form", "test_vo_sample_json"),
    M("pose composition divides by the scale", code("T[:3, 3] *= scale"), "T[:3, 3] /= scale",
      "test_compose_pose_closed_form"),
    M("reference keep-mask tested on the current points",
      code("_in_mask(ref.keep_mask, p_ref)"), "_in_mask(ref.keep_mask, p_cur)",
      "test_each_frame_mask_is_tested_on_its_own_points"),
    M("--control ignored by pixer-cv vo",
      r"^(\s*)control = parse_control\(args\.control\)$",
      r"\1control = parse_control(args.control) and None",
      "test_vo_control_and_plot_message"),
    M("replay checks the shape only", r"^(\s*)if image_key\(image\) != call\.key:",
      r"\1if False:", "test_replay_checks_frame_content_not_just_shape"),
    # ------------------------------------------------------------------ matching
    M("featureness order ignored", r'^(\s*)if order == "featureness" and len\(qi\):',
      r"\1if False:",
      "test_ratio_test_orders_exact", "test_ratio_rule_and_orders",
      "test_orders_and_prosac_on_real_frames"),
    M("ratio test accepts best = ratio · second",
      code("p[0].distance < ratio * p[1].distance"), "p[0].distance <= ratio * p[1].distance",
      "test_ratio_test_boundary_is_strict"),
    M("best-N by query order, not distance",
      code("matches = sorted(matches, key=lambda m: (m.distance, m.queryIdx))"),
      "matches = sorted(matches, key=lambda m: m.queryIdx)",
      "test_crosscheck_best_n_sorted_by_distance_then_query"),
    M("best-N without the cross-check", code("cv2.BFMatcher(int(norm), crossCheck=True)"),
      "cv2.BFMatcher(int(norm), crossCheck=False)",
      "test_crosscheck_best_n_sorted_by_distance_then_query"),
    # ------------------------------------------------------------------ metrics
    M("Umeyama scale as the plain sum of singular values",
      code("np.trace(np.diag(D) @ S)"), "D.sum()",
      "test_umeyama_sim3_of_a_reflected_set_closed_form"),
    M("Umeyama without the reflection guard",
      code("if np.linalg.det(U) * np.linalg.det(Vt) < 0:"), "if False:",
      "test_umeyama_se3_of_a_reflected_set_closed_form"),
    M("ATE as the mean distance, not the RMS",
      code("return float(np.sqrt(np.mean(np.sum((p_est - p_gt) ** 2, axis=1))))"),
      "return float(np.mean(np.sqrt(np.sum((p_est - p_gt) ** 2, axis=1))))",
      "test_ate_rmse_without_alignment_is_the_rms_distance"),
    M("trajectory length end to end",
      code("return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())"),
      "return float(np.linalg.norm(p[-1] - p[0]))",
      "test_trajectory_length_sums_the_steps"),
    M("RPE direction counts skipped frames",
      code("valid = (n_g > max(min_motion, 1e-12)) & (n_e > 1e-12)"),
      "valid = n_g > max(min_motion, 1e-12)",
      "test_rpe_exact_with_a_skipped_frame"),
    M("RPE min_motion from the mean step",
      code("min_motion = 0.1 * float(np.median(n_g))"), "min_motion = 0.1 * float(np.mean(n_g))",
      "test_rpe_exact_with_a_skipped_frame"),
    M("RPE min_motion inclusive",
      code("valid = (n_g > max(min_motion, 1e-12))"), "valid = (n_g >= max(min_motion, 1e-12))",
      "test_rpe_min_motion_is_strict"),
    # ------------------------------------------------------------------ geometry
    M("Sampson distance one-sided",
      code("den = Fx[:, 0] ** 2 + Fx[:, 1] ** 2 + Ftx[:, 0] ** 2 + Ftx[:, 1] ** 2"),
      "den = Fx[:, 0] ** 2 + Fx[:, 1] ** 2",
      "test_sampson_distance_is_two_sided_closed_form"),
    M("ground-truth F from T_cur_ref",
      code("T_ref_cur = np.linalg.inv(as_4x4(T_wc_ref)) @ as_4x4(T_wc_cur)"),
      "T_ref_cur = np.linalg.inv(as_4x4(T_wc_cur)) @ as_4x4(T_wc_ref)",
      "test_gt_fundamental_of_a_horizontal_baseline_closed_form"),
    M("baseline pairs need more than min_baseline",
      code("if np.linalg.norm(c[j] - c[i]) >= min_baseline:"),
      "if np.linalg.norm(c[j] - c[i]) > min_baseline:",
      "test_pairs_by_baseline_counts_an_exact_baseline"),
    M("baseline pairs: max_gap exclusive",
      code("for j in range(i + 1, min(len(c), i + max_gap + 1)):"),
      "for j in range(i + 1, min(len(c), i + max_gap)):",
      "test_pairs_by_baseline_max_gap_is_inclusive"),
    # ------------------------------------------------------------------ association / sequences
    M("association: the nearer lower stamp loses to the upper one",
      code("lo = np.clip(pos - 1, 0, len(ref_sorted) - 1)"),
      "lo = np.clip(pos, 0, len(ref_sorted) - 1)",
      "test_associate_nearest_lower_upper_and_tolerance",
      "test_tum_keeps_a_frame_whose_lower_stamp_is_near"),
    M("association ties go to the later stamp",
      code("np.abs(query - ref_sorted[lo]) <= np.abs(ref_sorted[hi] - query)"),
      "np.abs(query - ref_sorted[lo]) < np.abs(ref_sorted[hi] - query)",
      "test_associate_nearest_ties_go_to_the_earlier_stamp"),
    M("association tolerance exclusive",
      code("np.abs(reference[idx] - query) <= max_dt"), "np.abs(reference[idx] - query) < max_dt",
      "test_associate_nearest_lower_upper_and_tolerance"),
    M("every() forgets an earlier frame step",
      code('meta["frame_step"] = step * int(self.meta.get("frame_step", 1))'),
      'meta["frame_step"] = step',
      "test_every_takes_frames_0_step_2step"),
    M("skip() accepts skipping every frame",
      code("if not 0 < first < len(self):"), "if not 0 < first <= len(self):",
      "test_skip_drops_exactly_the_first_frames"),
    # ------------------------------------------------------------------ KLT
    M("KLT keeps tracks beyond the right border",
      code("(cur[:, 0] <= w - 1)"), "(cur[:, 0] <= w)",
      "test_bounds_status_and_finiteness"),
    M("KLT drops tracks on the left border", code("(cur[:, 0] >= 0)"), "(cur[:, 0] > 0)",
      "test_bounds_status_and_finiteness"),
    M("KLT forward-backward threshold exclusive",
      code("(err <= float(options.fb_max_px))"), "(err < float(options.fb_max_px))",
      "test_forward_backward_threshold_is_inclusive"),
    M("KLT ignores the backward status",
      code("good &= (st2.ravel() == 1) & (err <= float(options.fb_max_px))"),
      "good &= err <= float(options.fb_max_px)",
      "test_forward_backward_threshold_is_inclusive"),
    # ------------------------------------------------------------------ training targets
    M("keypoint target one-sided (no round trip)",
      code("target = ((nn12[i] == j) & (nn21[j] == i)).float()"),
      "target = (nn12[i] == j).float()",
      "test_silk_keypoint_target_needs_the_round_trip"),
    M("ground-truth correspondences not mutual",
      code("mutual = n21[j] == i"), "mutual = n21[j] >= 0",
      "test_mutual_correspondences_of_a_zoom_closed_form"),
    M("ground-truth correspondences check view 1's validity in view 2",
      code("n12 = nearest(warp_points(H_12, c), ok2)"), "n12 = nearest(warp_points(H_12, c), ok1)",
      "test_mutual_correspondences_respect_each_views_validity"),
    # ------------------------------------------------------------------ drop-in count contract
    M("ORB bare count min(cap, candidates) instead of its per-level quotas",
      code("return int(sum(min(q, int(c)) for q, c in zip(quotas, per_level)))"),
      "return min(int(cap), len(candidates))",
      "test_orb_bare_count_when_levels_run_short"),
    M("ORB level quotas without the remainder on the last level",
      code("quotas.append(max(int(nfeatures) - total, 0))"),
      "quotas.append(int(np.floor(per + np.float32(0.5))))",
      "test_orb_level_quotas_closed_form"),
    M("wrapper does not report cv2.Feature2D as its class",
      code("return _Feature2D if _Feature2D is not object else FeaturenessDetector"),
      "return FeaturenessDetector",
      "test_isinstance_feature2d_and_every_base_method_is_forwarded"),
    M("getMaxFeatures reports the bare cap, not what the wrapped call returns",
      code("return policy.target(n) if n > 0 else n"),
      "return n",
      "test_configured_count_getters_report_what_the_call_returns"),
    # ------------------------------------------------------------------ issue #26
    M("the lever is moved on the caller's detector instead of a twin",
      code("return Lever(target, knob, twin, original, widened)"),
      "getattr(target, knob.setter)(knob.over_value(original, self.factor)); return Lever(target, knob, target, original)",
      "test_shared_orb_two_wrappers_two_threads_and_bare_calls",
      "test_the_callers_setter_is_seen_and_never_overwritten"),
    M("a stale twin is kept after the caller changed its detector",
      code("if cached is not None and cached[0] == key:"),
      "if cached is not None:",
      "test_the_callers_setter_is_seen_and_never_overwritten",
      "test_over_detector_lever_refreshes_only_on_change"),
    M("any object with a .detector attribute is descended into",
      code("if isinstance(detector, DetectWithDescribe): found = find_knob(detector.detector)"),
      "if getattr(detector, 'detector', None) is not None:\n        found = find_knob(detector.detector)",
      "test_only_pixer_cvs_own_pair_is_descended_into",
      "test_wrap_of_a_wrap_keeps_the_cap"),
    M("learned adapters get no lever (no twin hook, plain cap)",
      code("return detector, LEARNED_CAP if learned else CAP_MAX"),
      "return None",
      "test_learned_detectors_have_a_lever"),
    M("no-lever passthrough still runs the network",
      code("if not self._policy.needs_maps() or self._passes_through():"),
      "if not self._policy.needs_maps():",
      "test_no_lever_and_keep_all_does_not_run_the_network"),
    M("policy parser truncates a non-integer count",
      code("if not math.isfinite(value) or value != int(value):"),
      "if not math.isfinite(value):",
      "test_every_documented_policy_text_parses"),
    # ------------------------------------------------------------------ issue #28
    M("RANSAC labels call every ratio-test match useful (outliers too)",
      code("labels[qi[inl], c] = 1"),
      "labels[qi, c] = 1",
      "test_labels_are_exact_on_synthetic_geometry_and_never_need_a_pose"),
    M("the position table is read without the half-pixel centre",
      code("u = torch.clamp(coord * n - 0.5, 0.0, float(n - 1))"),
      "u = torch.clamp(coord * n, 0.0, float(n - 1))",
      "test_the_table_is_read_as_cv2_resize_reads_it"),
    M("auto ignores a calibrated model's utility",
      code('if model is not None and getattr(model, "has_utility", False):'),
      "if False:",
      "test_calibrated_weights_drive_auto_and_keep_the_count"),
    M("a cap that is not reached adds no candidate (no second twin)",
      code("if lever.widened is None or len(cands.keypoints) >= limit:"),
      "if True:",
      "test_a_cap_not_reached_lowers_the_threshold_on_a_second_twin"),
    M("the held-out split leaks its first frame into training",
      code("return [f for f in frames if f.frame < cut], [f for f in frames if f.frame >= cut]"),
      "return [f for f in frames if f.frame <= cut], [f for f in frames if f.frame >= cut]",
      "test_labels_split_by_time_with_every_detector_on_one_side"),
    M("a resumed calibration restarts its step count",
      code('start, curve, wall0 = int(resume["step"]),'),
      'start, curve, wall0 = 0,',
      "test_training_resumes_where_it_stopped"),
    # ------------------------------------------------------------------ issue #33: float tail
    M("the float tail removes no Q/DQ pair",
      code("if src is None or src.name not in tail:"),
      "if True:",
      "test_removed_pairs_and_renamed_outputs", "test_numbers_by_hand"),
    M("the float tail runs into the quantised concat",
      code("if len(g.dynamic_inputs(c)) == 1 or not g.reaches_quantised_conv(c):"),
      "if True:",
      "test_tail_is_the_logit_and_its_sigmoid_not_the_concat"),
    M("quantize_onnx leaves the tail quantised",
      code("keep_tail_float(model, [n for n in FLOAT_NODES if n in present])"),
      "None",
      "test_quantize_another_model"),
    M("a graph output keeps its quantised copy's name",
      code('dq.output[0] = deq + "_quantised"'),
      "pass",
      "test_removed_pairs_and_renamed_outputs"),
    # ------------------------------------------------------------------ issue #33: twins
    M("plain_key ignores a dict's values",
      code("(plain_key(k), plain_key(v)) for k, v in value.items()"),
      "(plain_key(k), None) for k, v in value.items()",
      "test_plain_key_by_hand", "test_a_parameter_in_a_dict_is_seen_and_never_written"),
    M("plain_key drops the type tag (True keys as 1)",
      code("return (type(value).__name__, value)"),
      "return value",
      "test_plain_key_by_hand"),
    M("a user's Python detector is shallow-copied",
      code("return copy.copy(detector) if is_learned_adapter(detector) else copy.deepcopy(detector)"),
      "return copy.copy(detector)",
      "test_a_parameter_in_a_dict_is_seen_and_never_written"),
    M("an unkeyable user state is keyed by its simple attributes",
      code("attrs = plain_key(dict(vars(detector)))"),
      "attrs = tuple(sorted((k, v) for k, v in vars(detector).items() if isinstance(v, _SIMPLE)))",
      "test_state_that_cannot_be_keyed_gets_no_lever_and_the_warning"),
    M("vo --control reports a wrapped run",
      code('"wrapped": not args.bare and uncontrolled,'),
      '"wrapped": not args.bare,',
      "test_vo_control_names_the_control_not_pixer"),
    # ------------------------------------------------------------------ issue #34: pose statistics
    M("rotation error halves the trace the wrong way",
      code("c = (float(np.trace(np.asarray(R_est, np.float64).T @ np.asarray(R_gt, np.float64))) - 1.0) / 2.0"),
      "c = (float(np.trace(np.asarray(R_est, np.float64).T @ np.asarray(R_gt, np.float64))) - 1.0) / 3.0",
      "test_rotation_and_direction_errors_closed_form"),
    M("direction error forgets the lengths",
      code("c = float(a @ b) / (na * nb)"),
      "c = float(a @ b)",
      "test_rotation_and_direction_errors_closed_form"),
    M("the ground-truth relative pose is inverted",
      code("T = np.linalg.inv(as_4x4(T_wc_ref)) @ as_4x4(T_wc_cur)"),
      "T = np.linalg.inv(as_4x4(T_wc_cur)) @ as_4x4(T_wc_ref)",
      "test_gt_relative_pose_convention"),
    M("pose AUC counts an error equal to the threshold",
      code('last = int(np.searchsorted(e, thr, side="left"))'),
      'last = int(np.searchsorted(e, thr, side="right"))',
      "test_pose_auc_by_hand"),
    M("pose AUC recall is one step behind",
      code("ys = np.r_[0.0, np.arange(1, last + 1) / n, last / n]"),
      "ys = np.r_[0.0, np.arange(0, last) / n, last / n]",
      "test_pose_auc_by_hand"),
    M("a pose error at the threshold is a failure",
      code("return np.asarray(errors, np.float64) > float(threshold)"),
      "return np.asarray(errors, np.float64) >= float(threshold)",
      "test_failure_boundary_and_summary"),
    M("the sign test is one-sided",
      code("p = min(1.0, 2.0 * tail)"),
      "p = min(1.0, tail)",
      "test_sign_test_by_hand"),
    M("the sign test swaps wins and losses",
      code("wins, losses = int(np.sum(a < b)), int(np.sum(a > b))"),
      "wins, losses = int(np.sum(a > b)), int(np.sum(a < b))",
      "test_sign_test_by_hand", "test_paired_vs_by_hand"),
    M("the bootstrap mean weighs clusters, not cases",
      code("mean = float(s.sum() / c.sum())"),
      "mean = float(np.mean(s / c))",
      "test_cluster_bootstrap_by_hand"),
    # ------------------------------------------------------------------ issue #34: pose quality
    M("every seed is OpenCV's plain run",
      code("seed=frame_seed(s, frame) if s else None,"),
      "seed=None,",
      "test_seeds_coverage_and_the_inlier_floor"),
    M("a pose with too few inliers still counts",
      code("if rel.n_inliers < int(config.min_inliers):"),
      "if False:",
      "test_seeds_coverage_and_the_inlier_floor"),
    M("inlier coverage on 32-px cells",
      code("cells = (p_cur[rel.inliers] // int(config.coverage_cell)).astype(np.int64)"),
      "cells = (p_cur[rel.inliers] // 32).astype(np.int64)",
      "test_seeds_coverage_and_the_inlier_floor"),
    M("matched points taken in the wrong index space",
      code("return p_ref[t], p_cur[q]"),
      "return p_ref[q], p_cur[t]",
      "test_match_points_by_hand"),
    M("the controls keep every candidate",
      code("k = min(m, first.target(n_bare))"),
      "k = m",
      "test_every_selection_keeps_the_bare_count"),
    M("pairs of different sequences share a cluster",
      code('return str(row.get("path") or row.get("sequence", "")), i, j'),
      'return "", i, j',
      "test_paired_vs_by_hand"),
    # ------------------------------------------------------------------ issue #40: harness, spreads
    M("the frame cache recomputes a frame it holds",
      code("if i not in self.cache:"),
      "if True:",
      "test_frame_cache_counts_and_frees"),
    M("the log error drops its offset",
      code("LOG_OFFSET_DEG = 0.5"),
      "LOG_OFFSET_DEG = 1.0",
      "test_log_error_by_hand"),
    M("SSC returns the survivors of the wrong covering (side hi, fewer than n)",
      code("return np.sort(order[np.asarray(kept[:n], np.int64)])"),
      "return np.sort(order[np.asarray(kept[:n - 1], np.int64)])",
      "test_a_clustered_corner"),
    M("the quadtree splits the emptiest node first near n",
      code("key=lambda k: (-len(nodes[k][4]), k)"),
      "key=lambda k: (len(nodes[k][4]), k)",
      "test_quadtree_splits_the_fullest_node_first_near_n"),
    M("the count-adaptive cell rounds up",
      code("math.isqrt(h * w // int(n))"),
      "(math.isqrt(h * w // int(n)) + 1)",
      "test_auto_cell_by_hand"),
    # ------------------------------------------------------------------ issue #34: labels and the grid
    M("the infinite homography rotates the wrong way",
      code("H = K @ np.asarray(R_ji, np.float64) @ np.linalg.inv(K)"),
      "H = K @ np.asarray(R_ji, np.float64).T @ np.linalg.inv(K)",
      "test_parallax_by_hand"),
    M("the parallax target normalises by every keypoint's parallax",
      code("ref = float(np.median(par[ok]))"),
      "ref = float(np.median(par))",
      "test_parallax_target_by_hand"),
    M("the parallax target is not capped at 1",
      code("out[ok] = np.minimum(1.0, par[ok] / ref) if ref > 0 else 1.0"),
      "out[ok] = par[ok] / ref if ref > 0 else 1.0",
      "test_parallax_target_by_hand"),
    M("the step label's partner is always the next frame",
      code("j = i + int(step)"),
      "j = i + 1",
      "test_the_partner_is_step_frames_later"),
    M("the cell veto can empty a cell",
      code("n_veto = min(int(math.ceil(fraction * len(mine) - 1e-9)), len(mine) - 1)"),
      "n_veto = int(math.ceil(fraction * len(mine) - 1e-9))",
      "test_cell_veto_ties_go_by_response_and_a_cell_is_never_emptied"),
    M("the cell veto gives back the worst vetoed first",
      code("back = [i for i in order[::-1] if vetoed[i]][:short]"),
      "back = [i for i in order if vetoed[i]][:short]",
      "test_cell_veto_by_hand"),
    M("rank=utility ranks by S",
      code("key, tie = util[allowed], resp[allowed]"),
      "key, tie = s[allowed], resp[allowed]",
      "test_spread_ranked_by_utility_inside_the_grid"),
    M("a veto inside the cells widens short caps",
      code('return float(self.veto) > 0 and self.veto_by == "utility" and self.veto_in == "image"'),
      'return float(self.veto) > 0 and self.veto_by == "utility"',
      "test_spread_cell_veto_then_response"),
    # ------------------------------------------------------------------ issue #36: kinds a pass found unseen
    M("the ORB state key (and twin) forgets fastThreshold",
      code('("patchSize", "getPatchSize"), ("fastThreshold", "getFastThreshold")))'),
      '("patchSize", "getPatchSize")))',
      "test_the_orb_state_key_sees_every_parameter"),
    M("a learned adapter's state key sees only ints",
      code("attrs = tuple(sorted((k, v) for k, v in vars(detector).items() if isinstance(v, _SIMPLE)))"),
      "attrs = tuple(sorted((k, v) for k, v in vars(detector).items() if isinstance(v, int)))",
      "test_a_learned_adapters_state_key_sees_ints_floats_and_bools"),
    M("the second twin keeps the original cap",
      code("getattr(widened, knob.setter)(knob.over_value(original, self.factor))"),
      "getattr(widened, knob.setter)(original)",
      "test_the_second_twin_raises_the_cap_and_lowers_the_threshold"),
    M("spread:1 parses as a count of one",
      code("if first > 1.0:"),
      "if first >= 1.0:",
      "test_positional_spread_at_its_boundaries"),
    M("positional spread swaps cell and floor",
      code('for f, v in zip(("pool", "rank", "veto", "cell", "floor", "veto_by"), values[1:]):'),
      'for f, v in zip(("pool", "rank", "veto", "floor", "cell", "veto_by"), values[1:]):',
      "test_positional_spread_at_its_boundaries"),
    M("a bool passes as an integer field",
      code("ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))"),
      "ok = isinstance(value, (int, np.integer))",
      "test_bools_are_not_integers"),
    M("a bool passes as a number field",
      code("ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))"),
      "ok = isinstance(value, (int, float, np.integer, np.floating))",
      "test_bools_are_not_numbers"),
    M("rank=response breaks no tie by S",
      code("key, tie = resp[allowed], (None if s is None else s[allowed])"),
      "key, tie = resp[allowed], None",
      "test_rank_response_breaks_ties_by_s"),
    M("mask_area_pct is not a probe",
      code('"last_n_bare", "reported_cost_ms", "mask_area_pct",'),
      '"last_n_bare", "reported_cost_ms",',
      "test_the_probe_names"),
    M("inlier flags stay in RANSAC's shuffled order",
      code("inliers[perm] = inl_perm"),
      "inliers[:] = inl_perm",
      "test_relative_pose_inliers_are_in_input_order_under_a_seed"),
    M("frame times include frame 0",
      code("t_stats = t[1:] if len(t) > 1 else t"),
      "t_stats = t",
      "test_frame_log_times_leave_out_frame_zero"),
    M("the positive rate counts keypoints without a verdict",
      code("rate = float((lab[valid] == 1).mean()) if valid.any() else float(\"nan\")"),
      "rate = float((lab == 1).mean()) if valid.any() else float(\"nan\")",
      "test_positive_rate_and_class_weight_by_hand"),
    M("the class weight is inverted",
      code("pos_weight = torch.tensor(neg / max(pos, 1.0))"),
      "pos_weight = torch.tensor(pos / max(neg, 1.0))",
      "test_positive_rate_and_class_weight_by_hand"),
    M("the utility head's x is a pixel edge, not its centre",
      code("xs = (torch.cumsum(ones, dim=3) - 0.5) / ones.sum(dim=3, keepdim=True)"),
      "xs = (torch.cumsum(ones, dim=3) - 1.0) / ones.sum(dim=3, keepdim=True)",
      "test_the_utility_heads_coordinates_are_cell_centres"),
    M("the quantiser uses one scale per tensor",
      code("per_channel=True, activation_type=quantization.QuantType.QUInt8,"),
      "per_channel=False, activation_type=quantization.QuantType.QUInt8,",
      "test_the_quantiser_writes_seven_bit_per_channel_symmetric_weights"),
    M("the quantiser writes 8-bit weights",
      code("weight_type=quantization.QuantType.QInt8, reduce_range=True,"),
      "weight_type=quantization.QuantType.QInt8, reduce_range=False,",
      "test_the_quantiser_writes_seven_bit_per_channel_symmetric_weights"),
]


# --------------------------------------------------------------------------- locating
def _py_files(root: Path, sub: str) -> list[Path]:
    return sorted(p for p in (root / sub).rglob("*.py") if "__pycache__" not in p.parts)


def locate_pattern(root: Path, pattern: str) -> list[tuple[Path, re.Match[str], str]]:
    """Every match of ``pattern`` in the package: (file, match, file text)."""
    rx = re.compile(pattern, re.MULTILINE)
    hits = []
    for path in _py_files(root, PACKAGE):
        text = path.read_text(encoding="utf-8")
        hits.extend((path, m, text) for m in rx.finditer(text))
    return hits


def locate_test(root: Path, name: str) -> list[str]:
    """Node ids (relative to ``root``) of the test function ``name`` (``Class::name`` for a
    method): every ``def name(`` in ``tests/``."""
    cls_wanted, _, func = name.rpartition("::")
    rx = re.compile(rf"^(?P<indent>[ \t]*)(?:async[ \t]+)?def[ \t]+{re.escape(func)}[ \t]*\(", re.MULTILINE)
    ids = []
    for path in _py_files(root, TESTS):
        text = path.read_text(encoding="utf-8")
        for m in rx.finditer(text):
            rel = path.relative_to(root).as_posix()
            if not m.group("indent"):
                if not cls_wanted:
                    ids.append(f"{rel}::{func}")
                continue
            owner = None  # the nearest class above at a smaller indentation
            for line in reversed(text[: m.start()].splitlines()):
                cm = re.match(r"^([ \t]*)class[ \t]+(\w+)", line)
                if cm and len(cm.group(1)) < len(m.group("indent")):
                    owner = cm.group(2)
                    break
            if owner and (not cls_wanted or cls_wanted == owner):
                ids.append(f"{rel}::{owner}::{func}")
    return ids


@dataclass
class Resolved:
    mutation: Mutation
    status: str | None            # None = runnable, else STALE / AMBIGUOUS with a reason
    reason: str = ""
    path: Path | None = None
    span: tuple[int, int] = (0, 0)
    new_text: str = ""
    nodeids: tuple[str, ...] = ()
    root: Path = ROOT

    @property
    def where(self) -> str:
        """``file:line`` of the match (``-`` when there is none)."""
        if self.path is None:
            return "-"
        text = self.path.read_text(encoding="utf-8")
        return f"{self.path.relative_to(self.root).as_posix()}:{text.count(chr(10), 0, self.span[0]) + 1}"


def resolve(mut: Mutation, root: Path = ROOT) -> Resolved:
    hits = locate_pattern(root, mut.pattern)
    if not hits:
        return Resolved(mut, "STALE", f"pattern not found in {PACKAGE}/", root=root)
    if len(hits) > 1:
        files = sorted({f"{p.relative_to(root).as_posix()}:{t.count(chr(10), 0, m.start()) + 1}"
                        for p, m, t in hits})
        return Resolved(mut, "AMBIGUOUS", f"pattern matches {len(hits)} times: {', '.join(files)}",
                        root=root)
    path, match, text = hits[0]
    new_text = text[: match.start()] + match.expand(mut.replacement) + text[match.end():]
    if new_text == text:
        return Resolved(mut, "STALE", "the replacement leaves the code unchanged", root=root)
    nodeids: list[str] = []
    missing = []
    for name in mut.tests:
        found = locate_test(root, name)
        if not found:
            missing.append(name)
        nodeids.extend(n for n in found if n not in nodeids)
    if missing:
        return Resolved(mut, "STALE", f"no test function {', '.join(missing)} in {TESTS}/",
                        path, match.span(), new_text, root=root)
    return Resolved(mut, None, "", path, match.span(), new_text, tuple(nodeids), root)


# --------------------------------------------------------------------------- running
def copy_tree(work: Path) -> Path:
    tree = work / "tree"
    shutil.copytree(ROOT, tree, ignore=shutil.ignore_patterns(*COPY_IGNORE), symlinks=True)
    (tree / "results").mkdir(exist_ok=True)
    shared = ROOT.parent / "shared"   # the tests look for real data next to the checkout
    if shared.is_dir():
        (work / "shared").symlink_to(shared, target_is_directory=True)
    return tree


def run_pytest(tree: Path, nodeids: Sequence[str], timeout: float) -> tuple[str, str]:
    """(verdict, pytest's summary line): verdict is "failed", "passed", "error" or "timeout"."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    env.setdefault("PIXER_TEST_THREADS", "1")
    # "-o addopts=": a named test runs even where the default options deselect it (slow marks)
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-o", "addopts=",
           *nodeids]
    try:
        res = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout,
                             check=False)
    except subprocess.TimeoutExpired:
        return "timeout", f"no result within {timeout:.0f} s"
    lines = [ln for ln in res.stdout.strip().splitlines() if ln.strip()]
    summary = lines[-1] if lines else res.stderr.strip()[-200:]
    if res.returncode == 1 and re.search(r"\b\d+ failed\b", res.stdout):
        return "failed", summary
    if res.returncode == 0:
        return "passed", summary
    return "error", summary


def _short(nodeids: Sequence[str]) -> str:
    return " ".join(n.split("::")[-1] for n in nodeids)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="print the bugs and where they apply; run nothing")
    ap.add_argument("--only", action="append", default=[], metavar="NAME", help="run only this bug (repeatable)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copy of the tree")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the named tests")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run (default 600)")
    args = ap.parse_args(argv)

    names = [m.name for m in MUTATIONS]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        print(f"duplicate bug names: {sorted(dupes)}", file=sys.stderr)
        return 2
    chosen = MUTATIONS
    if args.only:
        unknown = [n for n in args.only if n not in names]
        if unknown:
            print(f"unknown bug(s): {unknown}; see --list", file=sys.stderr)
            return 2
        chosen = [m for m in MUTATIONS if m.name in args.only]

    resolved = [resolve(m) for m in chosen]
    if args.list:
        for r in resolved:
            state = r.status or "ok"
            print(f"{state:9s} {r.mutation.name}")
            print(f"          at {r.where}" + (f"  ({r.reason})" if r.reason else ""))
            print(f"          tests: {' '.join(r.nodeids) or ' '.join(r.mutation.tests)}")
        print(f"{len(resolved)} bugs")
        return 1 if any(r.status for r in resolved) else 0

    failures = 0
    t_start = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="pixer_mut_"))
    try:
        tree = copy_tree(work)
        runnable = [r for r in resolved if r.status is None]
        if runnable and not args.no_baseline:
            every = list(dict.fromkeys(n for r in runnable for n in r.nodeids))
            verdict, summary = run_pytest(tree, every, args.timeout)
            if verdict != "passed":
                print(f"BASELINE the named tests do not pass unmutated: {summary}")
                return 1
            print(f"baseline  {len(every)} named tests pass unmutated ({summary})")
        for r in resolved:
            name = r.mutation.name
            if r.status:
                failures += 1
                print(f"{r.status:9s} {name}  ({r.reason})")
                continue
            target = tree / r.path.relative_to(ROOT)
            original = target.read_text(encoding="utf-8")
            target.write_text(r.new_text, encoding="utf-8")
            t0 = time.perf_counter()
            try:
                verdict, summary = run_pytest(tree, r.nodeids, args.timeout)
            finally:
                target.write_text(original, encoding="utf-8")
            caught = verdict == "failed"
            failures += not caught
            label = "caught" if caught else ("MISSED" if verdict == "passed" else verdict.upper())
            print(f"{label:9s} {name}  [{r.where}; {time.perf_counter() - t0:.0f} s]  ({_short(r.nodeids)})"
                  + ("" if caught else f"  -> {summary}"), flush=True)
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    print(f"{len(resolved) - failures}/{len(resolved)} caught in {time.perf_counter() - t_start:.0f} s")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
