"""Trajectory files evo reads, and evo agreeing with pixer_cv's ATE and RPE (issue #37): a
synthetic trajectory with a known answer and a VO run on the bundled sample, in KITTI and TUM."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pixer_cv.eval.metrics import ate_rmse, rpe
from pixer_cv.eval.trajectory_io import rotation_to_quaternion, run_name, save_run, write_kitti, write_tum

evo = pytest.importorskip("evo")
from evo.core import metrics, sync  # noqa: E402
from evo.tools import file_interface  # noqa: E402


def _rz(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def _evo(gt_path, est_path, fmt):
    if fmt == "kitti":
        ref, est = file_interface.read_kitti_poses_file(str(gt_path)), file_interface.read_kitti_poses_file(str(est_path))
    else:
        ref, est = sync.associate_trajectories(file_interface.read_tum_trajectory_file(str(gt_path)),
                                               file_interface.read_tum_trajectory_file(str(est_path)))
    rpe_m = metrics.RPE(metrics.PoseRelation.rotation_angle_deg, delta=1, delta_unit=metrics.Unit.frames,
                        all_pairs=False)
    rpe_m.process_data((ref, est))
    est.align(ref, correct_scale=False)  # evo_ape -a: SE(3) Umeyama
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return ape.get_statistic(metrics.StatisticsType.rmse), rpe_m.get_statistic(metrics.StatisticsType.mean)


def test_quaternions_by_hand():
    assert np.allclose(rotation_to_quaternion(np.eye(3)), [0, 0, 0, 1])
    s = math.sqrt(0.5)
    assert np.allclose(rotation_to_quaternion(_rz(90)), [0, 0, s, s], atol=1e-12)
    assert np.allclose(rotation_to_quaternion(np.diag([1.0, -1, -1])), [1, 0, 0, 0])  # 180° about x
    assert run_name("ORB", "control spread:1", 2) == "ORB_control-spread-1_seed2"


def _synthetic():
    """GT: the four corners (±1, 0, ±1) of a square, no rotation. Estimate: each corner moved
    ±0.2 m along y (signs +, −, +, −: zero mean and uncorrelated with the corners, so the
    SE(3) alignment is the identity and ATE = 0.2 exactly), rotated k·1° about z at frame k
    (RPE rotation 1°), then moved by a rigid transform (which the alignment removes)."""
    corners = np.array([[1.0, 0, 1], [1, 0, -1], [-1, 0, -1], [-1, 0, 1]])
    gt = np.tile(np.eye(4), (4, 1, 1))
    gt[:, :3, 3] = corners
    est = gt.copy()
    est[:, 1, 3] = [0.2, -0.2, 0.2, -0.2]
    for k in range(4):
        est[k, :3, :3] = _rz(1.0 * k)
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = _rz(30.0), [5.0, -3.0, 1.0]
    return gt, G @ est


def test_synthetic_known_answer_in_both_formats(tmp_path):
    gt, est = _synthetic()
    assert ate_rmse(est, gt) == pytest.approx(0.2, abs=1e-9)
    assert rpe(est, gt).rot_deg == pytest.approx(1.0, abs=1e-9)
    paths = save_run(tmp_path, "synthetic", np.arange(4) * 0.1, gt, est, "E_x_seed0")
    for fmt in ("kitti", "tum"):
        a, r = _evo(tmp_path / "synthetic" / f"gt.{fmt}", paths[fmt], fmt)
        assert a == pytest.approx(0.2, abs=1e-6) and r == pytest.approx(1.0, abs=1e-6), fmt


def test_writers_refuse_bad_input(tmp_path):
    with pytest.raises(ValueError, match="poses must be"):
        write_kitti(tmp_path / "x.kitti", np.eye(4))
    with pytest.raises(ValueError, match="timestamps"):
        write_tum(tmp_path / "x.tum", [0.0], np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ValueError, match="increase"):
        write_tum(tmp_path / "x.tum", [0.0, 0.0], np.tile(np.eye(4), (2, 1, 1)))


def test_vo_on_the_sample_agrees_with_evo(tmp_path):
    from pixer_cv.cli import main

    out = tmp_path / "r.json"
    assert main(["vo", "sample", "--detector", "ORB", "--max-frames", "10", "--seeds", "1", "--quiet",
                 "--bare", "--json", str(out), "--save-trajectories", str(tmp_path / "traj")]) == 0
    summary = json.loads(out.read_text())
    d = tmp_path / "traj" / "kitti00_sample"
    assert sorted(p.name for p in d.iterdir()) == ["ORB_baseline_seed0.kitti", "ORB_baseline_seed0.tum",
                                                    "gt.kitti", "gt.tum"]
    for fmt in ("kitti", "tum"):
        a, r = _evo(d / f"gt.{fmt}", d / f"ORB_baseline_seed0.{fmt}", fmt)
        assert a == pytest.approx(summary["rmse_m"], abs=1e-6), fmt
        assert r == pytest.approx(summary["rpe_rot_deg"], abs=1e-6), fmt
