"""Policies retired from the package (issue #20), kept for the experiment scripts that
measured them (``sweep_default.py`` rounds 1–3, ``sweep_policies.py``). ``register()`` adds them
to ``pixer_cv.policies.POLICIES`` so those scripts' texts (``veto:0.3``, ``budget:1000``,
``spread-keep:0.5``, ``cell-veto:0.3``, ``veto-spread:0.5,0.2``, ``keypoint-keep:0.5``) parse.
Each has an equivalent ``spread:`` text except ``cell-veto``:
``spread-keep:k`` = ``spread:keep=k,pool=1``; ``budget:n`` = ``spread:n,pool=1``;
``keypoint-keep:k`` = ``spread:keep=k,pool=1,veto=1-k`` (up to rounding);
``veto-spread:k,d`` = ``spread:keep=k,pool=1,rank=response,veto=d``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pixer_cv.policies import (POLICIES, AreaKeep, Policy, Spread, check_by, check_fraction,
                               featureness_score, spread_select)


def _best_k(prob_at: np.ndarray, unc_at: np.ndarray, responses: np.ndarray, k: int,
            by: str) -> np.ndarray:
    """Indices (sorted) of the ``k`` keypoints with the highest S (``by="score"``) or the lowest
    U (``by="uncertainty"``); ties broken by higher detector response."""
    key = -featureness_score(prob_at, unc_at) if by == "score" else np.asarray(unc_at)
    order = np.lexsort((-np.asarray(responses, np.float64), key))
    return np.sort(order[:k])


@dataclass(frozen=True)
class KeypointKeepRatio(Policy):
    """Keep the fraction ``keep`` of detected keypoints with the highest S (or lowest U)."""

    keep: float = 0.5
    by: str = "score"
    name = "keypoint-keep"

    def __post_init__(self) -> None:
        AreaKeep.__post_init__(self)  # the same checks of keep and by

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None):
        return _best_k(prob_at, unc_at, responses, int(round(self.keep * len(points))), self.by)


@dataclass(frozen=True)
class Veto(Policy):
    """Drop the fraction ``drop`` of detected keypoints that PIXER rates least useful — the
    lowest S = P·(1−U) (``by="score"``) or the highest U (``by="uncertainty"``) — and keep the
    rest **in the detector's own order**, with no absolute cap: a detector that returns N
    keypoints returns N − ⌈drop·N⌉ (ties in S broken by detector response).

    This is the paper's use of F (remove the least useful, let the detector rank the rest) as a
    per-image keypoint quantile, so it is independent of the scale of U.
    """

    drop: float = 0.2
    by: str = "score"
    name = "veto"

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.drop) < 1.0:
            raise ValueError(f"drop must be in [0, 1), got {self.drop}")
        check_by(self.by)

    def n_kept(self, n: int) -> int:
        """How many of ``n`` keypoints survive: ``n − ⌈drop·n⌉``."""
        return int(n) - int(math.ceil(float(self.drop) * int(n) - 1e-9))

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None):
        n = len(points)
        k = self.n_kept(n)
        return None if k >= n else _best_k(prob_at, unc_at, responses, k, self.by)


@dataclass(frozen=True)
class CellVeto(Policy):
    """A local veto: in every ``cell`` × ``cell`` px cell, drop the fraction ``drop`` of that
    cell's keypoints with the lowest S = P·(1−U) (``round(drop · n_cell)``, halves up), keep
    the rest in the detector's order. The spatial distribution is kept (each cell thins by the
    same fraction), a lone keypoint in a cell is never dropped, and there is no count cap.
    """

    drop: float = 0.3
    cell: int = 32
    name = "cell-veto"

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.drop) < 1.0:
            raise ValueError(f"drop must be in [0, 1), got {self.drop}")
        if int(self.cell) <= 0:
            raise ValueError(f"cell must be positive, got {self.cell}")

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None):
        n = len(points)
        if n == 0 or self.drop == 0:
            return None
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        s = featureness_score(prob_at, unc_at).astype(np.float64)
        cells = (pts[:, 1] // self.cell).astype(np.int64) * 1_000_003 + (pts[:, 0] // self.cell).astype(np.int64)
        # within each cell: rank by S (ties: higher response first), 0 = best
        order = np.lexsort((-np.asarray(responses, np.float64), -s, cells))
        sorted_cells = cells[order]
        starts = np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]])
        counts = np.diff(np.r_[starts, n])
        rank = np.arange(n) - np.repeat(starts, counts)
        size = np.repeat(counts, counts)
        n_drop = np.floor(float(self.drop) * size + 0.5).astype(np.int64)
        keep = rank < size - n_drop
        return np.sort(order[keep])


@dataclass(frozen=True)
class VetoSpread(Spread):
    """``veto-spread:KEEP,DROP[,CELL]``: PIXER vetoes the ⌈DROP·N⌉ lowest-S keypoints, the
    detector's response ranks KEEP·N of the rest over the grid — exactly
    ``spread:keep=KEEP,pool=1,rank=response,veto=DROP,cell=CELL`` (this class only keeps the old
    text; the count rounds halves up now, where the retired class rounded them to even)."""

    name = "veto-spread"

    def __post_init__(self) -> None:
        super().__post_init__()
        if float(self.keep) + float(self.veto) > 1.0 + 1e-9:
            raise ValueError(f"keep + drop must be ≤ 1, got keep={self.keep}, drop={self.veto}")

    @classmethod
    def positional(cls, values: list) -> dict:
        if len(values) > 3:
            raise ValueError("too many arguments")
        out = dict(zip(("keep", "veto", "cell"), values))
        out.update(pool=1.0, rank="response")
        return out


@dataclass(frozen=True)
class Budget(Policy):
    """At most ``n`` keypoints ranked by S = P·(1−U), spread over a grid of ``cell`` px
    (:func:`spread_select`), so the budget does not clump in the most featureful region."""

    n: int = 1000
    cell: int = 32
    name = "budget"

    def __post_init__(self) -> None:
        if int(self.n) <= 0 or int(self.cell) <= 0:
            raise ValueError(f"n and cell must be positive, got n={self.n}, cell={self.cell}")

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None):
        if len(points) <= self.n:
            return None
        return spread_select(points, featureness_score(prob_at, unc_at), int(self.n), int(self.cell), responses)


@dataclass(frozen=True)
class SpreadKeepRatio(Policy):
    """Keep the fraction ``keep`` of detected keypoints, ranked by S = P·(1−U) and spread over
    a grid of ``cell`` px (:func:`spread_select`): :class:`Budget` with a relative count."""

    keep: float = 0.5
    cell: int = 32
    name = "spread-keep"

    def __post_init__(self) -> None:
        check_fraction(self.keep, "keep")
        if int(self.cell) <= 0:
            raise ValueError(f"cell must be positive, got {self.cell}")

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None):
        k = int(round(self.keep * len(points)))
        return spread_select(points, featureness_score(prob_at, unc_at), k, int(self.cell), responses)


LEGACY = (KeypointKeepRatio, Veto, CellVeto, VetoSpread, Budget, SpreadKeepRatio)


def register() -> None:
    """Make the retired policy texts parse (idempotent)."""
    for cls in LEGACY:
        if cls.name not in POLICIES:
            POLICIES.register(cls.name, cls)
