"""The utility head (issue #27): targets, AUC, the training sampler = the runtime sampler,
export with a third output, and the utility veto policy."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pixer_cv import Pixer
from pixer_cv.policies import parse_policy
from pixer_cv.runtime.pixer import CoarseMaps
from pixer_cv.runtime.preprocess import pixel_index
from pixer_cv.training.utility import (UtilityConfig, UtilityFrame, auc, evaluate, frame_target,
                                       sample_grid, sample_logits, split_held_out, train_head)


def test_frame_target_means_over_offsets_with_a_partner():
    labels = np.array([[1, -1], [0, 1], [-1, -1], [0, 0]], np.int8)
    target, has = frame_target(labels)
    assert has.tolist() == [True, True, False, True]
    assert target.tolist() == [1.0, 0.5, 0.0]


def test_auc_closed_form_and_ties():
    # pairs (pos, neg): (0.35 vs 0.1 ✓, vs 0.4 ✗), (0.8 vs both ✓) → 3 / 4
    assert auc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == 0.75
    assert auc(np.array([0.5, 0.5]), np.array([0, 1])) == 0.5  # a tie counts one half
    assert np.isnan(auc(np.array([0.1, 0.2]), np.array([1, 1])))


def test_training_samples_the_map_where_the_runtime_does():
    """sample_grid + sample_logits on a 10 × 15 map of a padded 40 × 60 input (image 37 × 58)
    equal CoarseMaps.utility_at at the keypoints' pixels (bilinear, half-pixel centres)."""
    rng = np.random.default_rng(1)
    util = rng.random((10, 15), dtype=np.float32)
    pts = np.column_stack([rng.uniform(0, 57.4, 100), rng.uniform(0, 36.4, 100)])
    got = sample_logits(torch.from_numpy(util)[None, None], sample_grid(pts, (37, 58), (40, 60))).numpy()
    coarse = CoarseMaps(util, util, (40, 60), (37, 58), lambda m: m, True, utility=util)
    rows, cols = pixel_index(pts, (37, 58))
    assert np.allclose(got, coarse.utility_at(rows, cols), atol=1e-5)


def _frames(net, n=4, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        img = torch.from_numpy(rng.random((1, 1, 32, 48), dtype=np.float32))
        res = net(img)
        pts = np.column_stack([rng.uniform(0, 47, 30), rng.uniform(0, 31, 30)])
        target = torch.from_numpy((pts[:, 0] < 24).astype(np.float32))  # left half useful
        out.append(UtilityFrame(res.features.detach().half(), torch.sigmoid(res.logits).detach().half(),
                                sample_grid(pts, (32, 48), (32, 48)), target, "g", i))
    return out


def test_train_head_learns_a_position_rule_and_reports():
    """Labels = 'left half of the image': the head sees the normalised x coordinate, so a few
    hundred steps separate them (held-out AUC near 1)."""
    torch.manual_seed(0)
    pixer = Pixer(preset="lite", backend="torch")
    net = pixer.net.eval()
    frames = _frames(net, 6)
    held_in, held_out = split_held_out(frames, 1 / 3)
    assert [f.frame for f in held_out] == [4, 5]
    record = train_head(net, held_in, UtilityConfig(steps=300, batch=4, lr=1e-2))
    assert record["steps"] == 300 and record["pos_weight"] > 0 and net.utility_head is not None
    assert evaluate(net.utility_head, held_out)["auc"] > 0.9


def test_utility_output_exports_and_runs_in_onnxruntime(kitti_frame):
    pytest.importorskip("onnxruntime")
    from pixer_cv.runtime.onnx import export_onnx

    from pixer_cv.model.network import PixerNet
    from pixer_cv.model.presets import PRESETS

    torch.manual_seed(0)
    net = PixerNet(PRESETS.get("lite"))
    net.add_utility_head()
    ref = Pixer(preset="lite", weights=net.state_dict(), backend="torch")  # loads the head too
    feat = ref.featureness(kitti_frame)
    assert feat.has_utility
    ort = Pixer.from_onnx(export_onnx(ref.net), backend="onnxruntime")
    pts = np.array([[10.3, 20.7], [600.2, 200.5], [1200.0, 370.0]])
    assert np.allclose(ort.featureness(kitti_frame).utility_at(pts), feat.utility_at(pts), atol=1e-5)
    with pytest.raises(ValueError, match="cannot run a graph with a utility head"):
        Pixer.from_onnx(export_onnx(ref.net), backend="cv2.dnn").featureness(kitti_frame)


def test_a_model_without_a_utility_head_says_so(kitti_frame):
    feat = Pixer.from_pretrained().featureness(kitti_frame)
    assert not feat.has_utility
    with pytest.raises(ValueError, match="no utility head"):
        feat.utility_at(np.array([[1.0, 1.0]]))


def test_spread_veto_by_utility_exact():
    """6 candidates, target 3, veto ⌈0.5·6⌉ = 3 capped at 6 − 3 = 3: the three lowest utility
    (indices 1, 3, 4) go; the rest (0, 2, 5) are the target — whatever their S or response."""
    pol = parse_policy("spread:keep=1,pool=1.5,rank=response,veto=0.5,veto_by=utility")
    assert pol.needs_utility() and pol.veto_by == "utility"
    pts = np.array([[i * 40.0, 5.0] for i in range(6)])
    prob = np.array([0.0, 0.9, 0.0, 0.9, 0.9, 0.0], np.float32)
    resp = np.array([1.0, 9.0, 2.0, 9.0, 9.0, 3.0], np.float32)
    util = np.array([0.8, 0.1, 0.7, 0.2, 0.3, 0.9], np.float32)
    chosen = pol.select(pts, prob, np.zeros(6, np.float32), resp, (10, 240), n_bare=3, utility_at=util)
    assert chosen.tolist() == [0, 2, 5]
    with pytest.raises(ValueError, match="needs the utility map"):
        pol.select(pts, prob, np.zeros(6, np.float32), resp, (10, 240), n_bare=3)
    with pytest.raises(ValueError):
        parse_policy("spread:veto=0.2,veto_by=area")
