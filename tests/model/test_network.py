"""Network presets: output sizes, parameter counts, FLOPs, Bayesian conversion."""
from __future__ import annotations

import pytest
import torch

from pixer_cv.model import PRESETS, build_model, count_conv_flops
from pixer_cv.model.bayesian import BayesConv2d, kl_divergence, set_stochastic, to_bayesian, to_mc_dropout


def test_presets_registry_rejects_unknown_names():
    assert {"LITE", "SILK-VGG4"} <= set(PRESETS.names())
    with pytest.raises(ValueError, match="unknown preset 'vgg'"):
        build_model("vgg")


def test_silk_vgg4_is_paper_faithful():
    net = build_model("silk-vgg4").eval()
    assert abs(net.silk_parameters() - 0.94e6) / 0.94e6 < 0.03
    with torch.no_grad():
        out = net(torch.rand(1, 1, 64, 80))
        d = net.descriptors(out.features)
        prob, unc = net.predict(torch.rand(1, 1, 64, 80))
    assert out.logits.shape == (1, 1, 64 - 18, 80 - 18)
    assert d.shape == (1, 128, 46, 62)
    assert torch.allclose(d.norm(dim=1), torch.ones(1, 46, 62), atol=1e-5)
    assert prob.shape == unc.shape == (1, 1, 46, 62)


def test_lite_is_within_two_gflop_at_kitti_size():
    net = build_model("lite")
    gflop = count_conv_flops(net, 376, 1248) / 1e9  # 1241 padded to a multiple of 8
    assert gflop <= 2.0
    assert gflop > 0.2  # sanity: the counter counts something
    with torch.no_grad():
        prob, unc = net.eval().predict(torch.rand(2, 1, 96, 128))
    assert prob.shape == unc.shape == (2, 1, 24, 32)
    assert ((prob >= 0) & (prob <= 1)).all() and ((unc >= 0) & (unc <= 1)).all()


def test_bayesian_conversion_passes_differ_deterministic_do_not():
    torch.manual_seed(0)
    net = build_model("lite").eval()
    bayes = to_bayesian(net).eval()
    n_var = sum(isinstance(m, BayesConv2d) for m in bayes.modules())
    assert n_var == sum(isinstance(m, torch.nn.Conv2d) for m in net.modules()) - 3  # U head stays
    x = torch.rand(1, 1, 64, 64)
    with torch.no_grad():
        a, b = bayes(x).logits, bayes(x).logits
        set_stochastic(bayes, False)
        c, d = bayes(x).logits, bayes(x).logits
        ref = net(x).logits
    assert not torch.equal(a, b)
    assert torch.equal(c, d) and torch.allclose(c, ref, atol=1e-5)
    kl = kl_divergence(bayes)
    assert torch.isfinite(kl) and kl > 0


def test_mc_dropout_alternative_is_stochastic():
    torch.manual_seed(0)
    net = to_mc_dropout(build_model("lite"), p=0.2).eval()
    x = torch.rand(1, 1, 64, 64)
    with torch.no_grad():
        assert not torch.equal(net(x).logits, net(x).logits)
        set_stochastic(net, False)
        assert torch.equal(net(x).logits, net(x).logits)


def test_kl_needs_variational_layers():
    with pytest.raises(ValueError, match="variational"):
        kl_divergence(build_model("lite"))
