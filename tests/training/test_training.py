"""Training: losses decrease on a fixed batch, exact resume, atomic/corrupt checkpoints, CLI guards."""
from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from pixer_cv.data.images import ImageFolder
from pixer_cv.training.checkpoint import load_checkpoint
from pixer_cv.training.losses import mutual_correspondences, silk_loss
from pixer_cv.training.pipeline import build_stage, run_stage
from pixer_cv.training.trainer import Trainer, TrainConfig, make_batch, resolve_device


@pytest.fixture(scope="module")
def image_dir(tmp_path_factory):
    from skimage import data

    d = tmp_path_factory.mktemp("imgs")
    imgs = [data.camera(), data.astronaut()[..., 0], data.coffee()[..., 1], data.brick(),
            data.grass(), data.text(), data.moon(), data.page()]
    for i, im in enumerate(imgs * 2):
        cv2.imwrite(str(d / f"img{i:02d}.png"), np.ascontiguousarray(im))
    return d


def _cfg(stage, image_dir, out, **kw):
    base = dict(stage=stage, data=str(image_dir), out=str(out), batch_size=2, crop=64,
                ckpt_every=5, lr=1e-3, mc_samples=4)
    base.update(kw)
    return TrainConfig(**base)


def test_mutual_correspondences_identity_and_shift():
    c = mutual_correspondences(np.eye(3), (8, 8), 4, 1.5)
    assert torch.equal(c.idx1, torch.arange(64)) and torch.equal(c.idx2, torch.arange(64))
    shift = np.array([[1, 0, 8.0], [0, 1, 0], [0, 0, 1]])  # two cells to the right
    c = mutual_correspondences(shift, (8, 8), 4, 1.5)
    assert len(c.idx1) == 8 * 6 and bool(((c.idx2 - c.idx1) == 2).all())


def test_silk_loss_is_low_for_perfect_descriptors():
    torch.manual_seed(0)
    d = torch.nn.functional.normalize(torch.randn(16, 8, 8), dim=0)
    corr = mutual_correspondences(np.eye(3), (8, 8), 4, 1.5)
    good = silk_loss(d, d, torch.full((1, 8, 8), 5.0), torch.full((1, 8, 8), 5.0), corr)
    bad = silk_loss(d, torch.nn.functional.normalize(torch.randn(16, 8, 8), dim=0),
                    torch.zeros(1, 8, 8), torch.zeros(1, 8, 8), corr)
    assert good.matched_fraction == 1.0 and good.total < bad.total
    assert good.keypoint < 0.01


def _fixed_batch_losses(stage, image_dir, out, steps=30):
    cfg = _cfg(stage, image_dir, out)
    data = ImageFolder(image_dir, "all", min_side=64)
    module, net, groups, _ = build_stage(cfg, data)
    opt = torch.optim.Adam(groups or [p for p in module.parameters() if p.requires_grad], lr=1e-3)
    batch = make_batch(data, net, cfg, 0)
    losses = []
    for i in range(steps):
        torch.manual_seed(i)
        module.train()
        loss, _ = module(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def test_all_stages_learn_and_hand_off(image_dir, tmp_path):
    torch.set_num_threads(1)
    l1 = _fixed_batch_losses("stage1", image_dir, tmp_path)
    assert np.mean(l1[-5:]) < np.mean(l1[:5])
    run_stage(_cfg("stage1", image_dir, tmp_path, steps=6), progress=False)
    l2 = _fixed_batch_losses("stage2", image_dir, tmp_path)
    assert np.isfinite(l2).all() and np.mean(l2[-5:]) < np.mean(l2[:5])
    run_stage(_cfg("stage2", image_dir, tmp_path, steps=4), progress=False)
    l3 = _fixed_batch_losses("stage3", image_dir, tmp_path)
    assert np.mean(l3[-5:]) < np.mean(l3[:5])
    summary = run_stage(_cfg("stage3", image_dir, tmp_path, steps=4), progress=False)
    from pixer_cv.runtime import Pixer

    p = Pixer.load(summary["weights"])
    assert p.meta["v_ref"] > 0 and set(p.meta["stages"]) == {"stage1", "stage2", "stage3"}
    run = json.loads((tmp_path / "stage1" / "run.json").read_text())
    assert run["data"]["images"] > 0 and "git_commit" in run and run["config"]["stage"] == "stage1"


def test_resume_reproduces_the_next_loss(image_dir, tmp_path):
    torch.set_num_threads(1)
    full = tmp_path / "full"
    cfg = _cfg("stage1", image_dir, full, steps=8, ckpt_every=4)
    data = ImageFolder(image_dir, "train", min_side=64)
    module, net, _, _ = build_stage(cfg, data)
    t = Trainer(cfg, module, net, data)
    seen = {}
    t.run(progress=False, on_step=lambda s, logs: seen.__setitem__(s, logs["loss"]))
    # A second run killed after step 4 (emulated: checkpoint at 4, new process state) resumes.
    part = tmp_path / "part"
    cfg4 = _cfg("stage1", image_dir, part, steps=4, ckpt_every=4)
    m4, n4, _, _ = build_stage(cfg4, data)
    Trainer(cfg4, m4, n4, data).run(progress=False)
    cfg8 = _cfg("stage1", image_dir, part, steps=8, ckpt_every=4)
    m8, n8, _, _ = build_stage(cfg8, data)
    t8 = Trainer(cfg8, m8, n8, data)
    t8.resume()
    assert t8.step == 4
    resumed = {}
    t8.run(progress=False, on_step=lambda s, logs: resumed.__setitem__(s, logs["loss"]))
    assert resumed[5] == pytest.approx(seen[5], rel=1e-6, abs=1e-7)
    assert resumed[8] == pytest.approx(seen[8], rel=1e-5, abs=1e-6)


def test_corrupt_checkpoint_and_guarded_out_dir(image_dir, tmp_path):
    cfg = _cfg("stage1", image_dir, tmp_path, steps=2)
    run_stage(cfg, progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        run_stage(cfg, progress=False)
    latest = tmp_path / "stage1" / "latest.pt"
    latest.write_bytes(latest.read_bytes()[:500])
    with pytest.raises(ValueError, match="latest.pt"):
        run_stage(cfg, resume=True, progress=False)
    with pytest.raises(FileNotFoundError, match="stage1"):
        run_stage(_cfg("stage2", image_dir, tmp_path / "other", steps=2), progress=False)
    assert load_checkpoint(tmp_path / "stage1" / "final.pt")["step"] == 2


def test_cli_train_all_small(image_dir, tmp_path):
    from pixer_cv.cli import main

    rc = main(["train", "all", "--data", str(image_dir), "--out", str(tmp_path / "r"), "--steps", "3",
               "--crop", "64", "--batch-size", "2", "--mc-samples", "2", "--no-progress",
               "--device", "auto"])
    assert rc == 0 and (tmp_path / "r" / "pixer_weights.pt").exists()
    run = json.loads((tmp_path / "r" / "stage1" / "run.json").read_text())
    assert run["config"]["device"] == "auto"
    # a device that does not exist fails before anything is written
    assert main(["train", "stage1", "--data", str(image_dir), "--out", str(tmp_path / "d"),
                 "--steps", "3", "--crop", "64", "--device", "warp-drive", "--no-progress"]) == 2
    assert not (tmp_path / "d").exists()
    assert main(["train", "stage1", "--data", str(image_dir), "--out", str(tmp_path / "r"),
                 "--steps", "3", "--crop", "64", "--no-progress"]) == 2   # exists, no --resume
    with pytest.raises(SystemExit):
        main(["train", "stage1", "--data", str(image_dir), "--out", "x", "--steps", "lots"])


@pytest.mark.slow
def test_sigkill_during_training_resumes(image_dir, tmp_path):
    out = tmp_path / "killed"
    args = [sys.executable, "-m", "pixer_cv", "train", "stage1", "--data", str(image_dir), "--out", str(out),
            "--steps", "400", "--crop", "64", "--batch-size", "2", "--ckpt-every", "3", "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    latest = out / "stage1" / "latest.pt"
    import time

    deadline = time.time() + 60
    while time.time() < deadline and not latest.exists():
        time.sleep(0.2)
    time.sleep(1.0)
    proc.kill()
    proc.wait()
    state = load_checkpoint(latest)               # never corrupt, even if killed mid-save
    assert state["step"] >= 3 and state["step"] % 3 == 0
    from pixer_cv.cli import main

    target = state["step"] + 2
    assert main(["train", "stage1", "--data", str(image_dir), "--out", str(out),
                "--steps", str(target), "--crop", "64", "--batch-size", "2", "--ckpt-every", "3",
                "--no-progress", "--resume"]) == 0
    assert load_checkpoint(out / "stage1" / "final.pt")["step"] == target


@pytest.mark.slow
@pytest.mark.parametrize("world", [2])
def test_torchrun_ddp_gloo_two_processes(image_dir, tmp_path, world):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={world}",
           "-m", "pixer_cv", "train", "stage1", "--data", str(image_dir), "--out", str(out),
           "--steps", "3", "--crop", "64", "--batch-size", "2", "--no-progress", "--force"]
    # one retry: this two-process gloo run was seen to abort once (SIGABRT in rank 1, exit -6)
    # on a loaded 2-core machine and pass when rerun; a real failure fails both attempts
    for attempt in range(2):
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=240,
                             env={**__import__("os").environ, "OMP_NUM_THREADS": "1"})
        if res.returncode == 0 or "Signal 6 (SIGABRT)" not in res.stderr:
            break
    assert res.returncode == 0, res.stderr[-2000:]
    assert load_checkpoint(out / "stage1" / "final.pt")["step"] == 3


def test_resolve_device_and_batch_to():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device(" CPU ") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    for bad in ("warp-drive", "meta", ""):
        with pytest.raises(ValueError, match="device"):
            resolve_device(bad)
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA"):
            resolve_device("cuda")
    from pixer_cv.training.losses import Correspondences
    from pixer_cv.training.stages import Batch

    b = Batch(torch.ones(2, 1, 8, 8), torch.zeros(2, 1, 8, 8),
              [Correspondences(torch.arange(3), torch.arange(3) + 1)])
    moved = b.to(torch.device("meta"))  # a real move, without a GPU
    assert moved.x1.device.type == moved.x2.device.type == "meta"
    assert moved.corr[0].idx1.device.type == moved.corr[0].idx2.device.type == "meta"
    assert b.x1.device.type == "cpu"  # the original is untouched


def test_stage1_init_fine_tunes_the_shipped_weights(image_dir, tmp_path):
    from pixer_cv.runtime.weights import pretrained_path

    shipped, _ = pretrained_path("default")
    first = {}
    for name, init in (("scratch", None), ("init", str(shipped))):
        cfg = _cfg("stage1", image_dir, tmp_path / name, steps=2, crop=128, init=init)
        module, net, groups, extra = build_stage(cfg, ImageFolder(str(image_dir), "all", min_side=64))
        batch = make_batch(ImageFolder(str(image_dir), "all", min_side=64), net, cfg, 0)
        with torch.no_grad():
            first[name] = module(batch)[1]
        if init:
            assert extra["init"]["sha256"] and extra["init"]["path"] == init
    # the trained network starts far better than a random one on the same batch
    assert first["init"]["loss"] < 0.8 * first["scratch"]["loss"]
    summary = run_stage(_cfg("stage1", image_dir, tmp_path / "run", steps=2, init=str(shipped)), progress=False)
    assert summary["steps"] == 2
    run = json.loads((tmp_path / "run" / "stage1" / "run.json").read_text())
    assert run["extra"]["init"]["path"] == str(shipped)
    with pytest.raises(ValueError, match="preset 'lite'"):
        build_stage(_cfg("stage1", image_dir, tmp_path / "v", preset="silk-vgg4", init=str(shipped)),
                    ImageFolder(str(image_dir), "all", min_side=64))
    with pytest.raises(ValueError, match="stage 1 only"):
        build_stage(_cfg("stage2", image_dir, tmp_path / "run", init=str(shipped)),
                    ImageFolder(str(image_dir), "all", min_side=64))
    from pixer_cv.cli import main

    assert main(["train", "stage2", "--data", str(image_dir), "--out", str(tmp_path / "c"),
                 "--init", str(shipped)]) == 2


def test_u_targets_are_bounded_and_distinct(camera):
    """The stage-3 targets: variance of P, relative variance (≤ 1 by construction), logit variance."""
    from pixer_cv.model.bayesian import to_bayesian
    from pixer_cv.model import build_model
    from pixer_cv.training.stages import U_TARGETS, mc_raw

    torch.manual_seed(0)
    bayes = to_bayesian(build_model("lite"), prior_scale=0.1, init_scale=0.05)
    x = torch.from_numpy(camera[:128, :128].astype(np.float32) / 255.0)[None, None]
    out = {t: mc_raw(bayes, x, 8, t) for t in U_TARGETS}
    for t, v in out.items():
        assert v.shape == (1, 1, 32, 32) and torch.isfinite(v).all() and (v >= 0).all(), t
    assert float(out["relative-variance"].max()) <= 1.0 + 1e-4   # Var ≤ m (1 − m) for [0, 1] values
    assert not torch.allclose(out["variance"], out["logit-variance"])
    with pytest.raises(ValueError, match="U target"):
        mc_raw(bayes, x, 4, "entropy")


def test_u_at_median_sets_the_scale(image_dir, tmp_path):
    """--u-at-median 0.1: v_ref = median / 0.1 of the same MC quantity the quantile rule uses."""
    from pixer_cv.model.bayesian import to_bayesian
    from pixer_cv.model import build_model
    from pixer_cv.training.pipeline import calibrate_variance

    torch.manual_seed(0)
    bayes = to_bayesian(build_model("lite"), prior_scale=0.1, init_scale=0.05)
    data = ImageFolder(str(image_dir), "all", min_side=64)
    q = _cfg("stage3", image_dir, tmp_path, v_ref_quantile=0.5)
    m = _cfg("stage3", image_dir, tmp_path, u_at_median=0.1)
    assert calibrate_variance(bayes, data, m) == pytest.approx(calibrate_variance(bayes, data, q) / 0.1, rel=1e-5)


def test_u_median_over_featureful_cells(image_dir, tmp_path):
    """--u-median-over featureful: the median over the cells whose MC mean P is in its top quartile."""
    from pixer_cv.model.bayesian import to_bayesian
    from pixer_cv.model import build_model
    from pixer_cv.training.pipeline import calibrate_variance

    torch.manual_seed(0)
    bayes = to_bayesian(build_model("lite"), prior_scale=0.1, init_scale=0.05)
    data = ImageFolder(str(image_dir), "all", min_side=64)
    a = calibrate_variance(bayes, data, _cfg("stage3", image_dir, tmp_path, u_at_median=0.1))
    f = calibrate_variance(bayes, data, _cfg("stage3", image_dir, tmp_path, u_at_median=0.1,
                                             u_median_over="featureful"))
    assert a > 0 and f > 0 and f != pytest.approx(a)
    with pytest.raises(ValueError, match="u_median_over"):
        calibrate_variance(bayes, data, _cfg("stage3", image_dir, tmp_path, u_at_median=0.1,
                                             u_median_over="sky"))


def test_ctrl_c_names_the_checkpoint_and_resume_says_what_it_redoes(image_dir, tmp_path, monkeypatch):
    """issue #47: Ctrl-C in `train` says where the checkpoint is and what --resume redoes; the
    resumed run says where it starts."""
    from pixer_cv.training import trainer as trainer_mod

    real = trainer_mod.Trainer.train_step
    said = []

    def stop_at_4(self, step):
        if step == 3:  # the 4th step: steps 1-3 done, the checkpoint (every 2) holds step 2
            raise KeyboardInterrupt
        return real(self, step)

    monkeypatch.setattr(trainer_mod.Trainer, "train_step", stop_at_4)
    cfg = _cfg("stage1", image_dir, tmp_path, steps=6, ckpt_every=2)
    with pytest.raises(KeyboardInterrupt):
        run_stage(cfg, progress=False, say=said.append)
    latest = tmp_path / "stage1" / "latest.pt"
    assert said == [f"stage1: interrupted at step 3 of 6; its checkpoint {latest} holds step 2: "
                    "--resume continues from there and redoes step 3"]
    from pixer_cv.training.pipeline import _redone

    assert (_redone(2, 2), _redone(2, 3), _redone(2, 5)) == ("", " and redoes step 3", " and redoes steps 3–5")
    monkeypatch.setattr(trainer_mod.Trainer, "train_step", real)
    said.clear()
    summary = run_stage(cfg, resume=True, progress=False, say=said.append)
    assert said == [f"stage1: resuming from {latest} at step 2 of 6"] and summary["steps"] == 6


def test_ctrl_c_before_the_first_checkpoint_and_resume_without_one(image_dir, tmp_path, monkeypatch):
    from pixer_cv.training import trainer as trainer_mod

    said = []

    def stop(self, step):
        raise KeyboardInterrupt

    cfg = _cfg("stage1", image_dir, tmp_path, steps=4, ckpt_every=2)
    monkeypatch.setattr(trainer_mod.Trainer, "train_step", stop)
    with pytest.raises(KeyboardInterrupt):
        run_stage(cfg, resume=True, progress=False, say=said.append)
    latest = tmp_path / "stage1" / "latest.pt"
    assert said == [f"stage1: no checkpoint at {latest}: starting from step 0",
                    "stage1: interrupted at step 0 of 4 before its first checkpoint (every 2 steps): "
                    "nothing saved, a rerun starts from step 0"]
