"""Mean-field Gaussian variational convolutions (stage 2) and MC-dropout (optional alternative).

``BayesConv2d`` keeps a Gaussian q(w) = N(μ, σ²) per weight, σ = softplus(ρ); each forward in
``stochastic`` mode draws one weight sample by reparameterisation (shared across the batch).
The prior is N(μ₀, σ_p²) centred on the stage-1 weights μ₀, with σ_p = ``prior_scale`` × RMS(μ₀)
of that layer, so the KL measures how far training moves and spreads the weights.
"""
from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F
from torch import nn


class BayesConv2d(nn.Module):
    """Drop-in variational replacement of an ``nn.Conv2d`` (weights Gaussian, bias deterministic)."""

    def __init__(self, conv: nn.Conv2d, *, prior_scale: float = 0.1, init_scale: float = 0.01) -> None:
        super().__init__()
        w = conv.weight.detach().clone()
        rms = float(w.pow(2).mean().sqrt().clamp_min(1e-8))
        self.stride, self.padding = conv.stride, conv.padding
        self.dilation, self.groups = conv.dilation, conv.groups
        self.weight_mu = nn.Parameter(w)
        sigma0 = init_scale * rms
        self.weight_rho = nn.Parameter(torch.full_like(w, math.log(math.expm1(sigma0))))
        self.bias = None if conv.bias is None else nn.Parameter(conv.bias.detach().clone())
        self.register_buffer("prior_mu", w.clone())
        self.register_buffer("prior_sigma", torch.tensor(prior_scale * rms))
        self.stochastic = True

    @property
    def weight_sigma(self) -> torch.Tensor:
        return F.softplus(self.weight_rho)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        w = self.weight_mu
        if self.stochastic:
            w = w + self.weight_sigma * torch.randn_like(w)
        return F.conv2d(x, w, self.bias, self.stride, self.padding, self.dilation, self.groups)

    def kl(self) -> torch.Tensor:
        """KL(q ‖ prior), summed over weights (closed form for Gaussians)."""
        s_q, s_p = self.weight_sigma, self.prior_sigma
        return (torch.log(s_p / s_q) + (s_q**2 + (self.weight_mu - self.prior_mu) ** 2) / (2 * s_p**2)
                - 0.5).sum()

    def to_conv(self) -> nn.Conv2d:
        """Deterministic conv with the posterior mean."""
        out, cin_g, kh, kw = self.weight_mu.shape
        conv = nn.Conv2d(cin_g * self.groups, out, (kh, kw), stride=self.stride, padding=self.padding,
                         dilation=self.dilation, groups=self.groups, bias=self.bias is not None)
        conv.weight.data.copy_(self.weight_mu.data)
        if self.bias is not None:
            conv.bias.data.copy_(self.bias.data)
        return conv


def _swap_convs(module: nn.Module, make) -> None:
    for name, child in module.named_children():
        if isinstance(child, nn.Conv2d):
            setattr(module, name, make(child))
        else:
            _swap_convs(child, make)


def to_bayesian(model: nn.Module, *, prior_scale: float = 0.1, init_scale: float = 0.01,
                skip: tuple = ("uncertainty_head",)) -> nn.Module:
    """Deep copy of ``model`` with every Conv2d (outside ``skip`` sub-modules) made variational."""
    model = copy.deepcopy(model)
    for name, child in model.named_children():
        if name in skip:
            continue
        if isinstance(child, nn.Conv2d):
            setattr(model, name, BayesConv2d(child, prior_scale=prior_scale, init_scale=init_scale))
        else:
            _swap_convs(child, lambda c: BayesConv2d(c, prior_scale=prior_scale, init_scale=init_scale))
    return model


def kl_divergence(model: nn.Module) -> torch.Tensor:
    """Sum of the KL terms of all variational layers of ``model``."""
    terms = [m.kl() for m in model.modules() if isinstance(m, BayesConv2d)]
    if not terms:
        raise ValueError("model has no variational layers (convert it with to_bayesian first)")
    return torch.stack(terms).sum()


def set_stochastic(model: nn.Module, stochastic: bool) -> None:
    """Switch weight sampling on/off (off = posterior-mean, deterministic)."""
    for m in model.modules():
        if isinstance(m, BayesConv2d):
            m.stochastic = stochastic
        elif isinstance(m, MCDropout):
            m.active = stochastic


class MCDropout(nn.Module):
    """Dropout2d that stays active at inference when ``active`` (MC-dropout alternative)."""

    def __init__(self, p: float = 0.1) -> None:
        super().__init__()
        self.p, self.active = p, True

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.dropout2d(x, self.p, training=self.active)


def to_mc_dropout(model: nn.Module, p: float = 0.1, skip: tuple = ("uncertainty_head",)) -> nn.Module:
    """Deep copy with an ``MCDropout`` after every ReLU (outside ``skip``): the optional
    MC-dropout alternative to the variational conversion (stage 2 then trains without KL)."""
    model = copy.deepcopy(model)

    def visit(module: nn.Module) -> None:
        for name, child in module.named_children():
            if name in skip:
                continue
            if isinstance(child, nn.ReLU):
                setattr(module, name, nn.Sequential(child, MCDropout(p)))
            else:
                visit(child)

    visit(model)
    return model
