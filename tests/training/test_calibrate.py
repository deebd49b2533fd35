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


def _toy_frames(n, seed, label):
    """A random lite net and ``n`` 32 × 48 frames of 20 points labelled by ``label(points)``."""
    from pixer_cv import Pixer
    from pixer_cv.training.utility import UtilityFrame, sample_grid

    torch.manual_seed(0)
    net = Pixer(preset="lite", backend="torch").net.eval()
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        res = net(torch.from_numpy(rng.random((1, 1, 32, 48), dtype=np.float32)))
        pts = np.column_stack([rng.uniform(0, 47, 20), rng.uniform(0, 31, 20)])
        frames.append(UtilityFrame(res.features.detach().half(), torch.sigmoid(res.logits).detach().half(),
                                   sample_grid(pts, (32, 48), (32, 48)),
                                   torch.from_numpy(label(pts).astype(np.float32)), "g", i))
    return net, frames


def test_training_resumes_where_it_stopped():
    """A run interrupted at step 7 and resumed from its checkpoint ends with the same head as
    an uninterrupted one."""
    from pixer_cv.training.utility import UtilityConfig, train_head

    net, frames = _toy_frames(5, seed=0, label=lambda pts: pts[:, 1] < 16)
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
    assert meta["policy"].startswith("pixer = Spread(") and "veto_by='utility'" in meta["policy"]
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


# ---------------------------------------------------------------- issue #35: defects a user would hit
def test_small_splits_and_the_labelled_frame_floor():
    from pixer_cv.data.utility_labels import FrameLabels
    from pixer_cv.training.calibrate import MIN_LABELLED_FRAMES

    def fl(i):
        return FrameLabels(i, np.zeros((1, 2), np.float32), np.zeros(1, np.float32), np.zeros(1, np.float32),
                           np.zeros(1, np.int32), np.ones((1, 1), np.int8), np.zeros(1, np.int32), (4, 4))

    held_in, held_out = split_labels([fl(3), fl(9)], 0.2)  # was an IndexError
    assert [f.frame for f in held_in] == [3] and [f.frame for f in held_out] == [9]
    assert [f.frame for f in split_labels([fl(i) for i in range(5)], 0.2)[1]] == [4]
    # both clamps: round(5 · 0.1) = 0 → at least one frame held in; round(5 · 0.99) = 5 → one held out
    assert [[f.frame for f in side] for side in split_labels([fl(i) for i in range(5)], 0.9)] == [[0], [1, 2, 3, 4]]
    assert [[f.frame for f in side] for side in split_labels([fl(i) for i in range(5)], 0.01)] == [[0, 1, 2, 3], [4]]
    # round(10 · 0.75) = round(7.5) = 8 (half to even): frames 8, 9 held out; two labels of frame 9 together
    frames = [fl(i) for i in range(10)] + [fl(9)]
    assert [f.frame for f in split_labels(frames, 0.25)[1]] == [8, 9, 9]
    with pytest.raises(ValueError, match="at least 2"):
        split_labels([fl(1)], 0.2)
    with pytest.raises(ValueError, match=f"max_labelled_frames >= {MIN_LABELLED_FRAMES}"):
        CalibrateConfig(max_labelled_frames=MIN_LABELLED_FRAMES - 1)


def test_the_label_cache_is_keyed_by_content_not_path(tmp_path, monkeypatch):
    from pixer_cv.training.calibrate import build_labels

    src = tmp_path / "rig"
    shutil.copytree(SAMPLE, src)
    cfg = CalibrateConfig(detectors=("ORB",), max_labelled_frames=5, labels=RansacLabelConfig(offsets=(1,)))
    work = tmp_path / "work"
    work.mkdir()
    first, _ = build_labels(open_footage(src), cfg, work)
    monkeypatch.chdir(tmp_path)
    again, _ = build_labels(open_footage("rig"), cfg, work)  # the same footage by a relative path
    assert len(list(work.glob("labels_*.npz"))) == 1
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(first, again))
    for f in sorted((src / "images").iterdir()):  # re-recorded in the same folder
        cv2.imwrite(str(f), cv2.flip(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE), 1))
    assert open_footage(src).content_digest() != open_footage(SAMPLE).content_digest()
    redone, _ = build_labels(open_footage(src), cfg, work)
    assert len(list(work.glob("labels_*.npz"))) == 2
    assert not np.array_equal(redone[0].points, first[0].points)


def test_ctrl_c_while_labelling_keeps_the_finished_frames_and_resumes(tmp_path):
    from pixer_cv.training.calibrate import build_labels

    cfg = CalibrateConfig(detectors=("ORB",), max_labelled_frames=6, labels=RansacLabelConfig(offsets=(1, 3)))
    (tmp_path / "whole").mkdir()
    want, want_info = build_labels(open_footage(SAMPLE), cfg, tmp_path / "whole")
    work = tmp_path / "work"
    work.mkdir()

    def stop_at_3(stage, done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_labels(open_footage(SAMPLE), cfg, work, stop_at_3)
    (partial,) = work.glob("*.partial.npz")
    from pixer_cv.data.utility_labels import load_labels

    assert len(load_labels(partial)[0]) == 3
    seen = []
    got, info = build_labels(open_footage(SAMPLE), cfg, work, lambda s, d, t: seen.append(d))
    assert seen == [4, 5, 6]  # only the rest was labelled
    assert [f.frame for f in got] == [f.frame for f in want]
    assert all(np.array_equal(a.labels, b.labels) and np.array_equal(a.points, b.points) for a, b in zip(got, want))
    # frames 0, 6, …, 30, two offsets each, every partner inside the 35 frames
    assert info["ORB"]["pairs"] == want_info["ORB"]["pairs"] == 12 and not list(work.glob("*.partial.npz"))


class _Killed(BaseException):
    """Stands for SIGKILL: nothing in pixer_cv sees it coming or catches it."""


def test_a_killed_labelling_resumes_from_its_last_checkpoint(tmp_path, monkeypatch):
    """Labels are saved every CHECKPOINT_FRAMES frames as they are made, not only on Ctrl-C;
    the resumed run takes the interrupted run's offsets (no second motion measurement)."""
    from pixer_cv.data import ransac_labels
    from pixer_cv.data.utility_labels import load_labels
    from pixer_cv.training.calibrate import CHECKPOINT_FRAMES, build_labels

    assert CHECKPOINT_FRAMES == 5
    cfg = CalibrateConfig(detectors=("ORB",), max_labelled_frames=7)  # offsets from the motion
    (tmp_path / "whole").mkdir()
    want, _ = build_labels(open_footage(SAMPLE), cfg, tmp_path / "whole")
    work = tmp_path / "work"
    work.mkdir()

    def kill_at_7(stage, done, total):
        if done == 7:
            raise _Killed

    with pytest.raises(_Killed):
        build_labels(open_footage(SAMPLE), cfg, work, kill_at_7)
    (partial,) = work.glob("*.partial.npz")
    kept, meta = load_labels(partial)
    assert len(kept) == 5 and meta["offsets"] == list(want[0].partners - want[0].frame)

    def no_second_measurement(*a, **k):
        raise AssertionError("the resumed run measured the motion again")

    monkeypatch.setattr(ransac_labels, "choose_offsets", no_second_measurement)
    seen = []
    got, _ = build_labels(open_footage(SAMPLE), cfg, work, lambda s, d, t: seen.append(d))
    assert seen[0] == 6 and len(got) == len(want)
    assert all(np.array_equal(a.labels, b.labels) and np.array_equal(a.points, b.points) for a, b in zip(got, want))


def test_ctrl_c_while_training_saves_the_finished_steps():
    from pixer_cv.training.utility import UtilityConfig, train_head

    net, frames = _toy_frames(4, seed=1, label=lambda pts: pts[:, 0] < 24)
    cfg = UtilityConfig(steps=15, batch=2)
    train_head(net, frames, cfg)
    want = {k: v.clone() for k, v in net.utility_head.state_dict().items()}
    saved = {}

    def interrupt(step, loss):
        if step == 14:  # the last curve point: Ctrl-C after 15 steps finished
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_head(net, frames, cfg, progress=interrupt, checkpoint=saved.update, checkpoint_every=1000)
    assert saved["step"] == 15
    train_head(net, frames, cfg, resume=saved)
    assert all(torch.allclose(net.utility_head.state_dict()[k], want[k], atol=1e-6) for k in want)


def test_refusals_name_real_flags_and_leave_no_folder(tmp_path, kitti_frame, capsys):
    import re

    from pixer_cv.cli import build_parser, main
    from pixer_cv.training.calibrate import DEFAULT_MINUTES

    small = cv2.resize(kitti_frame, (413, 125), interpolation=cv2.INTER_AREA)
    for i in range(25):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), small)
    assert main(["calibrate", str(tmp_path), "--out", str(tmp_path / "w.pt"), "--quiet", "--max-gap", "8"]) == 2
    err = capsys.readouterr().err
    assert "within 8 frames" in err
    parser = build_parser()
    calib = next(a for a in parser._subparsers._group_actions[0].choices.items() if a[0] == "calibrate")[1]
    known = {o for a in calib._actions for o in a.option_strings}
    named = set(re.findall(r"--[a-z][a-z-]+", err))
    assert named and named <= known, named - known
    assert not (tmp_path / "w.pt.calib").exists()  # a refused run leaves no folder
    args = parser.parse_args(["calibrate", str(tmp_path), "--out", "x.pt"])
    assert args.minutes is None and CalibrateConfig().minutes == DEFAULT_MINUTES == 5.0


def test_labels_at_the_clients_step_weighted_by_parallax(tmp_path):
    """Issue #35 item 1: --step 1 labels each frame against the next one, records each
    inlier's translational parallax (rotation removed with the fitted essential matrix) and
    trains on the parallax-weighted target; no pose is read."""
    from pixer_cv.data.step_labels import frames_with_targets
    from pixer_cv.training.calibrate import build_labels

    cfg = CalibrateConfig(detectors=("ORB",), steps=6, max_labelled_frames=6,
                          labels=RansacLabelConfig(offsets=(1,), parallax=True))
    (tmp_path / "w").mkdir()
    frames, info = build_labels(open_footage(SAMPLE), cfg, tmp_path / "w")
    assert info["ORB"]["offsets"] == [1]
    for f in frames:
        par, lab = f.extra["parallax"][:, 0], f.labels[:, 0]
        assert np.all(par[lab != 1] == 0) and np.all(par[lab == 1] >= 0) and par[lab == 1].mean() > 1.0
    t = frames_with_targets(frames)[0].extra["target"]
    assert np.all(t[frames[0].labels[:, 0] == 0] == 0) and 0 < t[frames[0].labels[:, 0] == 1].mean() < 1
    card = calibrate(open_footage(SAMPLE), tmp_path / "s.pt", cfg, log=lambda m: None)
    assert card["parallax_weighted"] is True and "parallax" in card["label"]


def test_cli_step_and_offsets_exclude_each_other(tmp_path, capsys):
    from pixer_cv.cli import main

    assert main(["calibrate", str(SAMPLE), "--out", str(tmp_path / "w.pt"), "--step", "1", "--offsets", "1,3"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["calibrate", str(SAMPLE), "--out", str(tmp_path / "w.pt"), "--step", "0"]) == 2
