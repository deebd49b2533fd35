"""pose_stats: errors, AUC, sign test and bootstrap on hand-made inputs (values by hand)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pixer_cv.eval.pose_stats import (FAILURE_DEG, cluster_bootstrap, direction_error_deg, failed,
                                      gt_relative_pose, pose_auc, rotation_error_deg, sign_test,
                                      summarise)


def _rz(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def test_rotation_and_direction_errors_closed_form():
    assert rotation_error_deg(_rz(3.0), np.eye(3)) == pytest.approx(3.0, abs=1e-9)
    assert rotation_error_deg(_rz(-170.0), _rz(10.0)) == pytest.approx(180.0, abs=1e-6)
    assert rotation_error_deg(np.eye(3), np.eye(3)) == 0.0
    a = math.radians(20.0)
    assert direction_error_deg([1, 0, 0], [math.cos(a), math.sin(a), 0]) == pytest.approx(20.0, abs=1e-9)
    assert direction_error_deg([0, 0, 2.0], [0, 0, -5.0]) == pytest.approx(180.0, abs=1e-9)
    assert direction_error_deg([3.0, 0, 0], [1.0, 1.0, 0]) == pytest.approx(45.0, abs=1e-9)  # lengths do not count
    with pytest.raises(ValueError, match="length 0"):
        direction_error_deg([0, 0, 0], [1, 0, 0])


def test_gt_relative_pose_convention():
    """X_ref = R·X_cur + t: the current camera 2 m ahead (+z) of the reference, turned 90°
    about z → R = Rz(90), t = (0, 0, 1)."""
    T_cur = np.eye(4)
    T_cur[:3, :3] = _rz(90.0)
    T_cur[:3, 3] = [0, 0, 2.0]
    R, t = gt_relative_pose(np.eye(4), T_cur)
    assert np.allclose(R, _rz(90.0), atol=1e-12) and np.allclose(t, [0, 0, 1.0], atol=1e-12)
    ref = np.eye(4)
    ref[:3, 3] = [1.0, 0, 0]  # the reference moved +x: cur sits at -x... in ref coordinates
    R, t = gt_relative_pose(ref, np.eye(4)[:3])
    assert np.allclose(R, np.eye(3)) and np.allclose(t, [-1.0, 0, 0])
    with pytest.raises(ValueError, match="same camera centre"):
        gt_relative_pose(np.eye(4), np.eye(4))


def test_pose_auc_by_hand():
    """errors 1, 2, 3: at 5° the curve (0,0)(1,⅓)(2,⅔)(3,1)(5,1) has area 1/6+1/2+5/6+2 = 3.5
    → 0.7; at 2° only the error 1 is below: (0,0)(1,⅓)(2,⅓): 1/6 + 1/3 = ½ → 0.25."""
    auc = pose_auc([3.0, 1.0, 2.0], (5.0, 2.0, 0.5))
    assert auc[5.0] == pytest.approx(0.7, abs=1e-12)
    assert auc[2.0] == pytest.approx(0.25, abs=1e-12)
    assert auc[0.5] == 0.0
    assert pose_auc([], (5.0,)) == {5.0: 0.0}
    with pytest.raises(ValueError):
        pose_auc([1.0], (0.0,))


def test_failure_boundary_and_summary():
    assert failed([FAILURE_DEG, FAILURE_DEG + 1e-9, 180.0]).tolist() == [False, True, True]
    s = summarise(np.array([[1.0, 2.0], [3.0, 180.0]]), rot=np.array([[0.1, 0.2], [0.3, 180.0]]))
    assert s["cases"] == 4 and s["failure_rate"] == 0.25 and s["median_deg"] == 2.5
    assert s["median_rot_deg"] == pytest.approx(0.25)
    assert s["p90_deg"] == pytest.approx(3.0 + 0.7 * 177.0)  # numpy's linear quantile


def test_sign_test_by_hand():
    st = sign_test([1, 2, 3, 4], [2, 2, 5, 1])
    assert st == {"wins": 2, "losses": 1, "ties": 1, "p": 1.0}  # 2·(C(3,0)+C(3,1))/8 = 1
    assert sign_test([0] * 5, [1] * 5)["p"] == pytest.approx(2 / 32)
    assert sign_test([1, 1], [1, 1]) == {"wins": 0, "losses": 0, "ties": 2, "p": 1.0}
    with pytest.raises(ValueError, match="shape"):
        sign_test([1, 2], [1])
    many = sign_test([0] * 1100 + [1] * 900, [1] * 1100 + [0] * 900)  # 2000 pairs: 2**n overflowed a float
    assert (many["wins"], many["losses"]) == (1100, 900) and 1e-6 < many["p"] < 1e-5


def test_cluster_bootstrap_by_hand():
    assert cluster_bootstrap([3.0], [4]) == (0.75, 0.75, 0.75)  # one cluster: no spread
    mean, lo, hi = cluster_bootstrap([1.0, -1.0], [2, 2], n_boot=4000)
    assert mean == 0.0 and lo == -0.5 and hi == 0.5  # resamples of 2 clusters: -½, 0, ½
    assert cluster_bootstrap([1.0, 0.0], [1, 3])[0] == 0.25  # cases weigh, not clusters (not ½)
    a = cluster_bootstrap([1.0, 0.0, 2.0], [1, 1, 1], seed=7)
    assert a == cluster_bootstrap([1.0, 0.0, 2.0], [1, 1, 1], seed=7)  # reproducible
    with pytest.raises(ValueError, match="at least one case"):
        cluster_bootstrap([1.0], [0])
    with pytest.raises(ValueError, match="equal-length"):
        cluster_bootstrap([1.0], [1, 1])


def test_log_error_by_hand():
    from pixer_cv.eval.pose_stats import LOG_OFFSET_DEG, log_error

    assert LOG_OFFSET_DEG == 0.5
    assert log_error(np.array([0.5, 0.0, 180.0])).tolist() == [0.0, math.log(0.5), math.log(180.5)]
    for bad in ([-1.0], [np.nan], [np.inf]):
        with pytest.raises(ValueError, match="finite"):
            log_error(np.array(bad))


def test_cluster_se_and_the_power_line_by_hand():
    """sums (1, 0, −1, 2) over counts (2, 2, 2, 2): mean 2/8 = ¼; residuals s − ¼·2 = ½, −½,
    −3/2, 3/2 → Σ² = 5; se = √(4/3 · 5) / 8. mde = (1.95996 + 0.84162)·se; relative to a
    reference rate 0.1 → mde / 0.1."""
    from pixer_cv.eval.pose_stats import Z_ALPHA, Z_POWER, cluster_se, resolvable_reduction

    se = math.sqrt(4.0 / 3.0 * 5.0) / 8.0
    assert cluster_se([1.0, 0.0, -1.0, 2.0], [2, 2, 2, 2]) == pytest.approx(se, abs=1e-15)
    assert math.isnan(cluster_se([1.0], [3]))
    assert cluster_se([1.0, 1.0], [2, 2]) == 0.0  # identical clusters: no spread
    out = resolvable_reduction([1.0, 0.0, -1.0, 2.0], [2, 2, 2, 2], 0.1)
    assert out["mde"] == pytest.approx((Z_ALPHA + Z_POWER) * se, abs=1e-15)
    assert out["relative"] == pytest.approx(out["mde"] / 0.1, abs=1e-12)
    assert resolvable_reduction([1.0, 0.0], [1, 1], 0.0)["relative"] == math.inf
    assert math.isnan(resolvable_reduction([1.0], [1], 0.5)["relative"])
    assert (Z_ALPHA, Z_POWER) == (pytest.approx(1.959964, abs=1e-6), pytest.approx(0.841621, abs=1e-6))
    for bad in (([1.0], [0]), ([1.0, 2.0], [1]), ([], [])):
        with pytest.raises(ValueError):
            cluster_se(*bad)
