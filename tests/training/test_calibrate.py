"""``pixer-cv calibrate`` (issue #28): no pose is read (same weights without the pose file),
the card says what was done, the weights drive ``auto``, training resumes exactly, and
unusable footage is refused with what was found."""
from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import pixer_cv
import pixer_cv.runtime.cpu
from pixer_cv.data.footage import open_footage
from pixer_cv.data.ransac_labels import FootageError, RansacLabelConfig
from pixer_cv.runtime.weights import read_weights
from pixer_cv.training.calibrate import CalibrateConfig, calibrate, split_labels

SAMPLE = Path(pixer_cv.__file__).parent / "samples" / "kitti00_sample"
FAST = CalibrateConfig(detectors=("ORB",), steps=12, minutes=5.0, max_labelled_frames=6,
                       labels=RansacLabelConfig(offsets=(1, 3)))


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """Calibrate on the bundled 35-frame sample, and on a copy of it without poses.txt."""
    root = tmp_path_factory.mktemp("calib")
    bare = root / "no_poses"
    shutil.copytree(SAMPLE, bare, ignore=shutil.ignore_patterns("poses.txt"))
    assert not (bare / "poses.txt").exists()
    with_poses = calibrate(open_footage(SAMPLE), root / "a.pt", FAST, log=lambda m: None)
    without = calibrate(open_footage(bare), root / "b.pt", FAST, log=lambda m: None)
    return root, with_poses, without


def test_calibrate_reads_no_pose_file(calibrated):
    root, a, b = calibrated
    sa, sb = read_weights(root / "a.pt")["state_dict"], read_weights(root / "b.pt")["state_dict"]
    assert set(sa) == set(sb) and any(k.startswith("utility_head.position") for k in sa)
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    strip = lambda labels: {d: {k: v for k, v in i.items() if k != "file"} for d, i in labels.items()}  # noqa: E731
    assert a["held_out"] == b["held_out"] and strip(a["labels"]) == strip(b["labels"])


def test_the_card_records_what_was_done(calibrated):
    root, card, _ = calibrated
    assert card["footage"]["frames"] == 35 and card["footage"]["intrinsics"] == "calib.txt"
    orb = card["labels"]["ORB"]
    assert orb["offsets"] == [1, 3] and orb["labelled_frames"] == 6 and 0 < orb["positive_rate"] < 1
    assert card["steps"] == 12 and card["train_wall_s"] > 0 and np.isfinite(card["last_loss"])
    assert 0 <= card["held_out"]["auc"] <= 1 and card["held_out"]["keypoints"] > 0
    assert 0 <= card["held_out_position_table_auc"] <= 1
    assert card["policy"].endswith("veto_by=utility")
    assert (root / "a.pt.json").is_file()
    assert not list((root / "a.pt.calib").glob("train_*.pt"))  # the checkpoint goes when done


def test_calibrated_weights_drive_auto_and_keep_the_count(calibrated, kitti_frame):
    root, _, _ = calibrated
    orb = cv2.ORB_create(800)
    w = pixer_cv.wrap(orb, weights=root / "a.pt")
    assert w.policy.veto_by == "utility" and w.policy.veto == 0.2 and w.policy.rank == "response"
    kps, des = w.detectAndCompute(kitti_frame, None)
    assert len(kps) == len(orb.detect(kitti_frame)) == des.shape[0]
    assert w.pixer.featureness(kitti_frame).has_utility
    with pytest.raises(ValueError, match="not both"):
        pixer_cv.wrap(orb, weights=root / "a.pt", model=pixer_cv.Pixer.from_pretrained())


def test_labels_split_by_time_with_every_detector_on_one_side():
    from pixer_cv.data.utility_labels import FrameLabels

    def fl(i):
        return FrameLabels(i, np.zeros((1, 2), np.float32), np.zeros(1, np.float32), np.zeros(1, np.float32),
                           np.zeros(1, np.int32), np.ones((1, 1), np.int8), np.zeros(1, np.int32), (4, 4))

    frames = [fl(i) for i in range(10)] + [fl(i) for i in range(10)]  # two detectors
    held_in, held_out = split_labels(frames, 0.2)
    assert sorted({f.frame for f in held_out}) == [8, 9] and len(held_out) == 4 and len(held_in) == 16


def test_training_resumes_where_it_stopped():
    """A run interrupted at step 7 and resumed from its checkpoint ends with the same head as
    an uninterrupted one."""
    from pixer_cv import Pixer
    from pixer_cv.training.utility import UtilityConfig, UtilityFrame, sample_grid, train_head

    torch.manual_seed(0)
    net = Pixer(preset="lite", backend="torch").net.eval()
    rng = np.random.default_rng(0)
    frames = []
    for i in range(5):
        res = net(torch.from_numpy(rng.random((1, 1, 32, 48), dtype=np.float32)))
        pts = np.column_stack([rng.uniform(0, 47, 20), rng.uniform(0, 31, 20)])
        frames.append(UtilityFrame(res.features.detach().half(), torch.sigmoid(res.logits).detach().half(),
                                   sample_grid(pts, (32, 48), (32, 48)),
                                   torch.from_numpy((pts[:, 1] < 16).astype(np.float32)), "g", i))
    cfg = UtilityConfig(steps=15, batch=3, grid_rows=2, grid_cols=3)
    train_head(net, frames, cfg)
    want = {k: v.clone() for k, v in net.utility_head.state_dict().items()}
    saved = {}

    def stop_at_7(state):
        saved.update(state)
        if state["step"] == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_head(net, frames, cfg, checkpoint=stop_at_7, checkpoint_every=7)
    record = train_head(net, frames, cfg, resume=saved)
    assert record["steps"] == 15
    got = net.utility_head.state_dict()
    assert all(torch.allclose(got[k], want[k], atol=1e-6) for k in want)


def test_unusable_footage_is_refused(tmp_path, kitti_frame):
    for i in range(8):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), kitti_frame)
    with pytest.raises(FootageError, match="8 frames: too short"):
        calibrate(open_footage(tmp_path), tmp_path / "w.pt", FAST, log=lambda m: None)
    with pytest.raises(ValueError, match=r"\.pt weight file"):
        calibrate(open_footage(tmp_path), tmp_path / "w.onnx", FAST, log=lambda m: None)


def test_cli_refuses_static_footage_in_one_line(tmp_path, kitti_frame, capsys):
    from pixer_cv.cli import main

    small = cv2.resize(kitti_frame, (413, 125), interpolation=cv2.INTER_AREA)  # a still camera, small frames
    for i in range(25):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), small)
    rc = main(["calibrate", str(tmp_path), "--out", str(tmp_path / "w.pt"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "too static to label" in err and "gap 1: 0.0 px" in err
    assert main(["calibrate", str(tmp_path), "--out", str(tmp_path / "w.pt"), "--detector", "NOPE"]) == 2
    assert "unknown feature type" in capsys.readouterr().err


def test_calibrated_weights_in_match_quality_and_int8_export(calibrated, kitti_frame, tmp_path):
    """--weights W with --policy auto measures the utility veto (the meta says what auto meant);
    `export --int8` writes a graph that keeps the utility output, close to float."""
    import json

    from pixer_cv import Pixer
    from pixer_cv.cli import main

    root, _, _ = calibrated
    out = tmp_path / "mq"
    assert main(["match-quality", "sample", "--min-baseline", "0.5", "--stride", "8", "--detectors", "ORB",
                 "--weights", str(root / "a.pt"), "--jobs", "1", "--out", str(out)]) == 0
    meta = json.loads((out / "match_quality.json").read_text())["meta"]
    assert meta["policy"].startswith("auto = Spread(") and "veto_by='utility'" in meta["policy"]
    onnx = tmp_path / "cal.int8.onnx"
    assert main(["export", "--weights", str(root / "a.pt"), "--onnx", str(onnx), "--int8",
                 "--calib", str(SAMPLE / "images"), "--calib-count", "4"]) == 0
    q = Pixer.from_onnx(onnx)
    assert q.backend_name == "onnxruntime-int8" and q.has_utility
    ref = Pixer.load(root / "a.pt", backend="torch")
    pts = np.random.default_rng(0).uniform([0, 0], [1240, 375], (300, 2))
    err = np.abs(q.featureness(kitti_frame).utility_at(pts) - ref.featureness(kitti_frame).utility_at(pts))
    assert err.max() < 0.15, f"int8 utility error {err.max():.3f} ({pixer_cv.runtime.cpu.isa_summary()})"
    assert pixer_cv.wrap(cv2.ORB_create(500), model=q).policy.veto_by == "utility"
