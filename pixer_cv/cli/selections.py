"""The policy rows every measuring command shares (``pose-quality``, ``hpatches``): the default
as ``default`` (with its policy named) and PIXER's learned choice as ``pixer`` (issue #46).

A row called ``pixer`` always means PIXER's learned choice (:func:`pixer_cv.policies.pixer` of
the model: the shipped weights, or ``--weights``); nothing labels a no-learning selection so.
"""
from __future__ import annotations

from typing import Any, List, Optional

DEFAULT_ROW = "default"
"""The row of ``--policy`` (``auto`` = what ``pixer_cv.wrap`` does by default)."""

PIXER_ROW = "pixer"
"""The row of PIXER's learned choice."""


def policy_choices(policy: str, weights: Optional[str]) -> List[Any]:
    """``[Choice("default", --policy), Choice("pixer", PIXER's learned choice)]``.

    ``--policy auto`` without ``--weights`` is the no-learning default of ``wrap``; with
    ``--weights`` it is PIXER of those weights (as ``wrap(weights=...)``). The ``pixer`` row is
    left out when it is the same policy as the default, or when it would draw from other
    candidates (another over-detection factor: every row must share the candidates).
    """
    from ..eval.pose_quality import Choice
    from ..policies import pixer, resolve_policy
    from ..runtime.pixer import Pixer

    model = Pixer.load(weights)
    chosen = resolve_policy(policy=policy, model=model if weights is not None else None)
    out = [Choice(DEFAULT_ROW, chosen, model)]
    learned = pixer(model)
    if learned != chosen and (learned.over_detection(), learned.widens()) == (chosen.over_detection(), chosen.widens()):
        out.append(Choice(PIXER_ROW, learned, model))
    return out


def policy_text(policy: str, weights: Optional[str]) -> str:
    """The policy a ``default`` row measured, in words (``auto = Spread(...)``)."""
    from ..policies import resolve_policy

    if policy.strip().lower() not in ("auto", "pixer"):
        return policy
    model = None
    if weights is not None or policy.strip().lower() == "pixer":
        from ..runtime.pixer import Pixer

        model = Pixer.load(weights)
    return f"{policy.strip().lower()} = {resolve_policy(policy=policy, model=model)!r}"
