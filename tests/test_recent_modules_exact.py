"""Exact values for the modules of issues #26-#29 (issue #36 item 1), by the kinds of silent
bug a planted-bug pass found unseen: the twin's state key, the second twin, the policy parser's
boundaries and type checks, the response tie-break, the probe names, the pose core's inlier
flags under a seed, FrameLog's times, calibrate's positive rate and class weight, the utility
head's coordinates and the quantiser's settings."""
from __future__ import annotations


import cv2
import numpy as np
import pytest
import torch

from pixer_cv.overdetect import OverDetector
from pixer_cv.policies import Spread, parse_policy
from pixer_cv.twin import state_key


# ---------------------------------------------------------------- twin
@pytest.mark.parametrize("setter, value", [
    ("setMaxFeatures", 501), ("setScaleFactor", 1.3), ("setNLevels", 7), ("setEdgeThreshold", 21),
    ("setFirstLevel", 1), ("setWTA_K", 3), ("setScoreType", cv2.ORB_FAST_SCORE), ("setPatchSize", 25),
    ("setFastThreshold", 9)])
def test_the_orb_state_key_sees_every_parameter(setter, value):
    orb = cv2.ORB_create(500)
    before = state_key(orb)
    getattr(orb, setter)(value)
    assert state_key(orb) != before


def test_a_learned_adapters_state_key_sees_ints_floats_and_bools():
    from pixer_cv import features

    det = features.create("SILK")
    base = state_key(det)
    for attr, value in (("nms_radius", 3), ("threshold", 0.25), ("border", 5)):
        old = getattr(det, attr)
        setattr(det, attr, value)
        assert state_key(det) != base, attr
        setattr(det, attr, old)
    assert state_key(det) == base


# ---------------------------------------------------------------- overdetect: the second twin
def test_the_second_twin_raises_the_cap_and_lowers_the_threshold():
    sift = cv2.SIFT_create(2000, contrastThreshold=0.04)
    lever = OverDetector(sift, 1.5, widen=True).lever()
    assert lever.twin.getNFeatures() == 3000 and lever.twin.getContrastThreshold() == pytest.approx(0.04)
    assert lever.widened.getNFeatures() == 3000
    assert lever.widened.getContrastThreshold() == pytest.approx(0.04 / 1.5)
    assert sift.getNFeatures() == 2000 and sift.getContrastThreshold() == pytest.approx(0.04)
    gftt = cv2.GFTTDetector_create(1000, 0.01, 5)
    lever = OverDetector(gftt, 1.5, widen=True).lever()
    assert lever.widened.getMaxFeatures() == 1500
    assert lever.widened.getQualityLevel() == pytest.approx(0.01 / 1.5)
    assert OverDetector(gftt, 1.5, widen=False).lever().widened is None


# ---------------------------------------------------------------- policies: parser and types
def test_positional_spread_at_its_boundaries():
    assert (parse_policy("spread:1").keep, parse_policy("spread:1").n) == (1.0, 0)
    assert (parse_policy("spread:2").n, parse_policy("spread:2").keep) == (2, 1.0)
    assert parse_policy("spread:0.5,2").pool == 2.0
    full = parse_policy("spread:1,1.5,response,0.2,16,3,utility")
    assert (full.keep, full.pool, full.rank, full.veto, full.cell, full.floor, full.veto_by) == \
        (1.0, 1.5, "response", 0.2, 16, 3, "utility")
    with pytest.raises(ValueError, match="integer"):
        parse_policy("spread:1.5")
    with pytest.raises(ValueError, match="too many"):
        parse_policy("spread:1,1.5,response,0.2,16,3,utility,x")


@pytest.mark.parametrize("field", ["n", "cell", "floor"])
def test_bools_are_not_integers(field):
    with pytest.raises(TypeError, match="integer"):
        Spread(**{field: True})


@pytest.mark.parametrize("field", ["keep", "pool", "veto"])
def test_bools_are_not_numbers(field):
    with pytest.raises(TypeError, match="number"):
        Spread(**{field: True})


def test_rank_response_breaks_ties_by_s():
    """One cell, equal responses: where S = P·(1−U) is computed (a veto) the higher S goes
    first; the no-learning control (no veto) runs no network and keeps the detector's order;
    rank=score breaks its ties by response."""
    pts = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    prob, unc = np.array([0.2, 0.8, 0.1]), np.zeros(3)
    resp = np.array([5.0, 5.0, 1.0])
    vetoing = Spread(n=1, pool=1.0, rank="response", veto=0.3)  # vetoes the lowest S (index 2)
    assert vetoing.select(pts, prob, unc, resp, (32, 32)).tolist() == [1]
    assert Spread(n=1, pool=1.0, rank="response").select(pts, prob, unc, resp, (32, 32)).tolist() == [0]
    tied_s = np.array([0.5, 0.5])
    assert Spread(n=1, pool=1.0, rank="score").select(pts[:2], tied_s, unc[:2], np.array([1.0, 3.0]),
                                                      (32, 32)).tolist() == [1]


# ---------------------------------------------------------------- protocols
def test_the_probe_names():
    from pixer_cv.protocols import PROBES

    assert PROBES == {"last_n_bare", "reported_cost_ms", "mask_area_pct", "last_featureness",
                      "keypoint_featureness", "supports_score_weight"}


# ---------------------------------------------------------------- eval/core
def test_relative_pose_inliers_are_in_input_order_under_a_seed():
    """A seed shuffles the correspondences for RANSAC; the inlier flags come back in the
    caller's order: exactly the 8 planted outliers are False."""
    from pixer_cv.eval.core import estimate_relative_pose

    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    rng = np.random.default_rng(4)
    X = np.c_[rng.uniform(-4, 4, 80), rng.uniform(-3, 3, 80), rng.uniform(6, 20, 80)]
    t = np.array([0.2, 0.0, 1.0])
    proj = lambda P: (P @ K.T)[:, :2] / P[:, 2:3]  # noqa: E731
    ref, cur = proj(X + t), proj(X)
    bad = np.array([3, 11, 17, 29, 40, 51, 66, 79])
    radial = cur[bad] - [420.0, 240.0]  # from the epipole (t = (0.2, 0, 1)): move across the lines
    cur[bad] += 30.0 * np.c_[-radial[:, 1], radial[:, 0]] / np.linalg.norm(radial, axis=1, keepdims=True)
    for est in ("ransac", "usac"):
        rel = estimate_relative_pose(ref, cur, K, seed=5, estimator=est)
        assert np.flatnonzero(~rel.inliers).tolist() == bad.tolist(), est
        assert rel.n_inliers == 72


def test_frame_log_times_leave_out_frame_zero():
    from pixer_cv.eval.core import FrameLog, Tracker

    gt = np.tile(np.eye(4), (3, 1, 1))
    gt[:, 2, 3] = [0.0, 1.0, 2.0]
    tracker = Tracker(np.eye(3), gt, seed=0)
    log = FrameLog()
    for kp, ms in ((100, 500.0), (90, 10.0), (80, 30.0)):
        log.add(kp, kp // 2, kp // 4, ms, True)
    res = log.result(tracker, "s", "d", 0, None)
    assert res.frame_ms_median == 20.0 and res.frame_ms_mean == 20.0
    assert res.kp_mean == 90.0 and res.n_matches.tolist() == [50, 45, 40]
    assert res.frame_ms.tolist() == [500.0, 10.0, 30.0]


# ---------------------------------------------------------------- training: calibrate and the head
def test_positive_rate_and_class_weight_by_hand():
    from pixer_cv.data.utility_labels import FrameLabels
    from pixer_cv.training.calibrate import label_stats

    f = FrameLabels(0, np.zeros((3, 2), np.float32), np.zeros(3, np.float32), np.zeros(3, np.float32),
                    np.zeros(3, np.int32), np.array([[1, -1], [0, 0], [-1, -1]], np.int8),
                    np.zeros(2, np.int32), (4, 4))
    assert label_stats([f]) == {"keypoints": 3, "labelled": 2, "positive_rate": round(1 / 3, 4)}
    from pixer_cv import Pixer
    from pixer_cv.training.utility import UtilityConfig, UtilityFrame, sample_grid, train_head

    torch.manual_seed(0)
    net = Pixer(preset="lite", backend="torch").net.eval()
    res = net(torch.zeros(1, 1, 32, 32))
    frame = UtilityFrame(res.features.detach().half(), torch.sigmoid(res.logits).detach().half(),
                         sample_grid(np.array([[1.0, 1], [5, 5], [9, 9], [13, 13]]), (32, 32), (32, 32)),
                         torch.tensor([1.0, 0.0, 0.0, 0.5]), "g", 0)
    record = train_head(net, [frame], UtilityConfig(steps=1, batch=1))
    assert record["pos_weight"] == round(2.5 / 1.5, 4)  # negatives 2.5 / positives 1.5


def test_the_utility_heads_coordinates_are_cell_centres():
    """A 1 × 2 position table (0, 1), the MLP's output zeroed: on a 4-wide map the logits are
    the tents at x = (j + ½)/4 = ⅛, ⅜, ⅝, ⅞ → u = clamp(2x − ½, 0, 1) = 0, ¼, ¾, 1."""
    from pixer_cv.model.network import UtilityHead

    head = UtilityHead(channels=2, hidden=4, context_channels=2, dilation=1, grid_rows=1, grid_cols=2)
    with torch.no_grad():
        head.mlp[-1].weight.zero_()
        head.mlp[-1].bias.zero_()
        head.position.table.copy_(torch.tensor([[0.0, 1.0]]))
    out = head(torch.zeros(1, 2, 3, 4), torch.zeros(1, 1, 3, 4))
    assert out.shape == (1, 1, 3, 4)
    assert torch.allclose(out[0, 0], torch.tensor([[0.0, 0.25, 0.75, 1.0]] * 3), atol=1e-7)


# ---------------------------------------------------------------- runtime/quantize: its settings
def test_the_quantiser_writes_seven_bit_per_channel_symmetric_weights(camera):
    onnx = pytest.importorskip("onnx")
    from onnx import numpy_helper

    from pixer_cv.runtime.onnx import export_onnx
    from pixer_cv.runtime.pixer import Pixer
    from pixer_cv.runtime.quantize import WEIGHT_RANGE, quantize_onnx

    graph = onnx.load_from_string(quantize_onnx(export_onnx(Pixer.from_pretrained(backend="torch").net),
                                                [camera])).graph
    init = {t.name: numpy_helper.to_array(t) for t in graph.initializer}
    dq = [n for n in graph.node if n.op_type == "DequantizeLinear" and init.get(n.input[0]) is not None
          and init[n.input[0]].dtype == np.int8]
    assert len(dq) == 8  # the eight quantised convolutions' weights
    for n in dq:
        w, scale, zero = init[n.input[0]], init[n.input[1]], init[n.input[2]]
        assert int(np.abs(w.astype(np.int32)).max()) <= WEIGHT_RANGE  # reduce_range: 7-bit
        assert scale.shape == (w.shape[0],) and not np.any(zero)  # per channel, symmetric
    acts = [init[n.input[2]] for n in graph.node if n.op_type == "QuantizeLinear"]
    assert acts and all(z.dtype == np.uint8 for z in acts)  # u8 activations
