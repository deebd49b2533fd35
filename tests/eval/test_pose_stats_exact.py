"""pose_stats by hand where mutmut found the suite silent (issue #41 item 5): boundaries exactly
at the thresholds, the clipping before acos, the bootstrap's level and seed, messages."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv.eval import pose_stats as ps


def _axis_angle(axis, deg):
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    th = math.radians(deg)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def test_as_4x4_adds_exactly_the_homogeneous_row_and_names_bad_shapes():
    T = ps.as_4x4(np.arange(12).reshape(3, 4))
    assert T.dtype == np.float64 and T[3].tolist() == [0.0, 0.0, 0.0, 1.0] and T[:3].ravel().tolist() == list(range(12))
    with pytest.raises(ValueError, match=r"^pose must be 3x4 or 4x4, got \(2, 4\)$"):
        ps.as_4x4(np.zeros((2, 4)))


def test_translation_boundaries_at_1e_12():
    T = np.eye(4)
    T[0, 3] = 1e-12  # exactly the limit: still a direction
    R, t = ps.gt_relative_pose(np.eye(4), T)
    assert t.tolist() == [1.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="^the two poses have the same camera centre: no translation direction$"):
        ps.gt_relative_pose(np.eye(4), np.eye(4))
    assert ps.direction_error_deg([1e-12, 0, 0], [0, 1e-12, 0]) == pytest.approx(90.0, abs=1e-9)
    column = np.array([[1.0], [0.0], [0.0]])  # (3, 1) vectors are read as (3,)
    assert ps.direction_error_deg(column, [0, 2, 0]) == ps.direction_error_deg([0, 2, 0], column) == 90.0
    for a, b in (([0, 0, 0], [1, 0, 0]), ([1, 0, 0], [0, 0, 0])):
        with pytest.raises(ValueError, match="^a translation of length 0 has no direction$"):
            ps.direction_error_deg(a, b)


def test_rounding_past_plus_minus_one_is_clipped_before_acos():
    """trace(RᵀR) and a·b/(|a||b|) round past ±1 for some inputs: the angle is then 0 or 180,
    never a math domain error."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        axis, deg = rng.normal(size=3), rng.uniform(0, 180)
        R = _axis_angle(axis, deg)
        assert ps.rotation_error_deg(R, R) < 1e-5
        assert abs(ps.rotation_error_deg(np.eye(3), _axis_angle(axis, 180.0)) - 180.0) < 1e-5
        v = rng.normal(size=3)
        assert ps.direction_error_deg(v, 3.0 * v) < 1e-5
        assert abs(ps.direction_error_deg(v, -2.0 * v) - 180.0) < 1e-5


def test_pose_auc_at_the_threshold_and_without_errors():
    """An error exactly at the threshold is not below it: recall 0 → AUC 0 (side='left').
    No errors: 0 at every threshold. Non-positive thresholds are refused by name."""
    assert ps.pose_auc([5.0], [5.0]) == {5.0: 0.0}
    assert ps.pose_auc([2.5], [5.0]) == {5.0: 0.75}  # ramp to (2.5, 1): 1.25, then held: 2.5; / 5
    assert ps.pose_auc([], [5.0, 10.0]) == {5.0: 0.0, 10.0: 0.0}
    assert ps.pose_auc(np.array([[1.0, 6.0], [2.0, 3.0]]), [5.0]) == ps.pose_auc([1.0, 6.0, 2.0, 3.0], [5.0])
    with pytest.raises(ValueError, match=r"^AUC thresholds must be > 0, got 0.0$"):
        ps.pose_auc([1.0], [5.0, 0.0])


def test_sign_test_p_is_at_most_one():
    """One win, one loss: tail = (C(2,0) + C(2,1)) / 4 = ¾ → p = min(1, 1.5) = 1."""
    assert ps.sign_test([1.0, 2.0], [2.0, 1.0]) == {"wins": 1, "losses": 1, "ties": 0, "p": 1.0}
    assert ps.sign_test([1.0], [2.0]) == {"wins": 1, "losses": 0, "ties": 0, "p": 1.0}
    with pytest.raises(ValueError, match=r"^paired samples differ in shape: \(2,\) vs \(1,\)$"):
        ps.sign_test([1.0, 2.0], [1.0])


def test_cluster_bootstrap_level_seed_and_draws_by_hand():
    """Three clusters; 9 resamples drawn here with the same generator: the interval is the
    (1 − level)/2 and (1 + level)/2 quantiles of the resampled ratio means."""
    sums, counts = np.array([1.0, 0.0, 3.0]), np.array([2.0, 1.0, 3.0])
    draws = np.random.default_rng(0).integers(0, 3, size=(9, 3))
    stats = sums[draws].sum(axis=1) / counts[draws].sum(axis=1)
    for level in (0.95, 0.5):
        lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
        assert ps.cluster_bootstrap(sums, counts, n_boot=9, level=level) == (4 / 6, float(lo), float(hi))
    assert ps.cluster_bootstrap(sums, counts, n_boot=9) == ps.cluster_bootstrap(sums, counts, n_boot=9, seed=0)
    rng = np.random.default_rng(3)  # seven clusters of continuous values: every resample count shows
    many, sizes = rng.normal(size=7), rng.integers(1, 5, size=7).astype(float)
    assert ps.cluster_bootstrap(many, sizes) == ps.cluster_bootstrap(many, sizes, n_boot=2000, seed=0, level=0.95)
    assert ps.cluster_bootstrap(many, sizes) != ps.cluster_bootstrap(many, sizes, n_boot=2001)
    assert ps.cluster_bootstrap(sums, counts, n_boot=9) != ps.cluster_bootstrap(sums, counts, n_boot=9, seed=1)
    with pytest.raises(ValueError, match="^sums and counts must be equal-length, non-empty 1-D sequences$"):
        ps.cluster_bootstrap(np.ones((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="^sums and counts must be equal-length, non-empty 1-D sequences$"):
        ps.cluster_bootstrap([], [])
    with pytest.raises(ValueError, match="^every cluster needs at least one case$"):
        ps.cluster_bootstrap([1.0], [0.0])


def test_log_error_se_and_the_power_line_edges():
    with pytest.raises(ValueError, match="^pose errors must be finite and >= 0 degrees$"):
        ps.log_error([-1.0])
    with pytest.raises(ValueError, match="^sums and counts must be equal-length, non-empty 1-D sequences with counts > 0$"):
        ps.cluster_se([1.0], [0.0])
    assert math.isnan(ps.cluster_se([1.0], [2.0]))
    one = ps.resolvable_reduction([1.0], [2.0], 0.0)  # one cluster: no SE, whatever the rate
    assert math.isnan(one["mde"]) and math.isnan(one["relative"])
    never = ps.resolvable_reduction([1.0, -1.0], [2.0, 2.0], 0.0)
    assert never["relative"] == math.inf and never["mde"] > 0


def test_summarise_uses_its_threshold_and_handles_no_cases():
    s = ps.summarise(np.array([[1.0, 6.0], [20.0, 2.0]]), threshold=5.0)
    assert s["failure_rate"] == 0.5 and s["median_deg"] == 4.0 and s["cases"] == 4
    assert s["auc"] == {f"{k:g}": v for k, v in ps.pose_auc([1.0, 6.0, 20.0, 2.0]).items()}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "mean of empty slice": the empty case is handled
        empty = ps.summarise(np.zeros((0, 3)), rot=np.zeros((0, 3)))
    assert empty["cases"] == 0
    assert all(math.isnan(empty[k]) for k in ("median_deg", "p90_deg", "failure_rate", "median_rot_deg"))


def test_cluster_bootstrap_one_and_zero_clusters_by_explicit_checks(monkeypatch):
    """Issue #47 item 5. One cluster: (mean, mean, mean) by an explicit check — nothing is
    drawn (the generator is never made), whatever n_boot, seed or level. Zero clusters, a
    resample count below 1 and a level outside (0, 1) are ValueErrors that say so (they were
    an IndexError, numpy's "negative dimensions", a numpy quantile message, or a silent
    min/max "interval" at level 1)."""
    def no_generator(*args, **kwargs):
        raise AssertionError("one cluster must not be resampled")

    monkeypatch.setattr(ps.np.random, "default_rng", no_generator)
    assert ps.cluster_bootstrap([1.0], [3.0]) == (1 / 3, 1 / 3, 1 / 3)
    assert ps.cluster_bootstrap([-2.0], [4], n_boot=1, seed=99, level=0.5) == (-0.5, -0.5, -0.5)
    assert all(type(v) is float for v in ps.cluster_bootstrap(np.array([0.0]), np.array([2])))
    monkeypatch.undo()
    with pytest.raises(ValueError, match="^sums and counts must be equal-length, non-empty 1-D sequences$"):
        ps.cluster_bootstrap(np.zeros(0), np.zeros(0))
    for n_boot in (0, -3):
        with pytest.raises(ValueError, match=f"^n_boot must be >= 1, got {n_boot}$"):
            ps.cluster_bootstrap([1.0, 2.0], [1, 1], n_boot=n_boot)
    for level in (0.0, 1.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="^level must be strictly between 0 and 1"):
            ps.cluster_bootstrap([1.0, 2.0], [1, 1], level=level)
    assert ps.cluster_bootstrap([1.0, 2.0], [1, 1], n_boot=1)[0] == 1.5  # one resample is allowed
