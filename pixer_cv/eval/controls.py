"""Equal-count keypoint selections — the controls every PIXER claim is measured against —
defined once, used by ``pixer-cv table``, ``pixer-cv vo --control``, ``pixer-cv
match-quality`` and ``pixer-cv pose-quality`` alike (:data:`SELECTORS`):

* ``random`` — a uniform random subset;
* ``response`` — the top ``n`` by detector response;
* ``spread`` — the top ``n`` by detector response, spread round-robin over a 32-px grid
  (:func:`pixer_cv.policies.spread_select`; the selection of
  ``Spread(rank="response", pool=1)``): the strongest no-learning control;
* ``ssc`` — suppression via square covering (Bailo et al. 2018) of the response-ranked points,
  exact n (:func:`pixer_cv.spreads.ssc_select`; the selection of ``Spread(rank="response",
  layout="ssc")``);
* ``quadtree`` — ORB-SLAM's quadtree distribution, the best response per node, exact n
  (:func:`pixer_cv.spreads.quadtree_select`; ``Spread(rank="response", layout="quadtree")``);
* ``score-top`` — the top ``n`` by PIXER's S = P·(1 − U), no spreading (match-quality);
* ``position-prior`` — knows only *where* a keypoint is: the :data:`PRIOR_VETO` fraction
  with the lowest :class:`~pixer_cv.eval.position_prior.PositionPrior` value is vetoed, the
  rest ranked by response over the grid (match-quality).

The VO front-ends run those that read only points and responses (:data:`CONTROLS`) on the candidates the wrapped
detector chooses from, keeping ``⌊f·n + ½⌋`` of the bare count n (:func:`pixer_cv.policies.keep_count`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..policies import keep_count
from ..registry import Registry
from ..spreads import quadtree_select, spread_select, ssc_select

if TYPE_CHECKING:  # annotations only
    from .position_prior import PositionPrior

Control = Tuple[str, float]
"""``(selector name, fraction)``: a VO control, e.g. ``("spread", 1.0)``."""

PRIOR_VETO = 0.2
"""The position-prior control vetoes this fraction of the keypoints (lowest prior first), then
the detector's response ranks the rest over the grid (the probe of issue #22)."""


@dataclass(frozen=True)
class Inputs:
    """What a selector may read besides points and responses: ``rng`` (random), ``cell`` (grid
    selectors), ``score`` (N,) S (score-top), ``prior`` and the image ``shape`` (position-prior)."""

    rng: Optional[np.random.Generator] = None
    cell: int = 32
    score: Optional[np.ndarray] = None
    prior: Optional["PositionPrior"] = None
    shape: Optional[Tuple[int, int]] = None


Selector = Callable[[np.ndarray, np.ndarray, int, Inputs], np.ndarray]
"""``fn(points (N, 2) float64, responses (N,) float64, n < N, inputs)`` → indices (any order)."""


def _random(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    if inp.rng is None:
        raise ValueError("the random selection needs a numpy Generator")
    return inp.rng.choice(len(pts), size=n, replace=False)


def _response(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    return np.argsort(-resp, kind="stable")[:n]


def _spread(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    return spread_select(pts, resp, n, int(inp.cell))


def _ssc(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    return ssc_select(pts, resp, n)


def _quadtree(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    return quadtree_select(pts, resp, n)


def _score_top(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    if inp.score is None:
        raise ValueError("the score-top selection needs S at the keypoints")
    return np.lexsort((-resp, -np.asarray(inp.score)))[:n]


def _position_prior(pts: np.ndarray, resp: np.ndarray, n: int, inp: Inputs) -> np.ndarray:
    if inp.prior is None or inp.shape is None:
        raise ValueError("the position-prior selection needs a PositionPrior and the image shape")
    m = len(pts)
    score = inp.prior.score(pts, inp.shape)
    n_veto = min(int(np.ceil(PRIOR_VETO * m - 1e-9)), m - n)
    allowed = np.sort(np.lexsort((resp, score))[n_veto:])  # ties: the weaker response vetoed first
    return allowed[spread_select(pts[allowed], resp[allowed], n, int(inp.cell))]


SELECTORS: Registry[Selector] = Registry("selection")
for _name, _fn in (("random", _random), ("response", _response), ("spread", _spread), ("ssc", _ssc),
                   ("quadtree", _quadtree), ("score-top", _score_top), ("position-prior", _position_prior)):
    SELECTORS.register(_name, _fn)
SELECTOR_NAMES = ("random", "response", "spread", "ssc", "quadtree", "score-top", "position-prior")

CONTROLS = ("random", "response", "spread", "ssc", "quadtree")
"""The selections the VO front-ends run as controls (they need only points and responses)."""


def select(kind: str, points: np.ndarray, responses: np.ndarray, n: int,
           rng: Optional[np.random.Generator] = None, cell: int = 32, *,
           score: Optional[np.ndarray] = None, prior: Optional["PositionPrior"] = None,
           shape: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """Indices (sorted ascending, int64) of ``n`` of the keypoints, chosen by ``kind``.

    Args:
        kind: a name in :data:`SELECTORS`.
        points: (N, 2) float (x, y); responses: (N,) detector responses (higher = stronger).
        n: how many to keep (all when ``n ≥ N``).
        rng / cell / score / prior / shape: what the selector reads (:class:`Inputs`).
    """
    if kind.lower() not in SELECTORS:
        raise ValueError(f"unknown selection {kind!r}; choose from {SELECTOR_NAMES}")
    m = len(points)
    n = max(int(n), 0)
    if n >= m:
        return np.arange(m, dtype=np.int64)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    resp = np.asarray(responses, np.float64).reshape(-1)
    chosen = SELECTORS.get(kind)(pts, resp, n, Inputs(rng, int(cell), score, prior, shape))
    return np.sort(np.asarray(chosen)).astype(np.int64)


def parse_control(text: Optional[str]) -> Optional[Control]:
    """Parse ``"KIND:FRACTION"``, KIND in :data:`CONTROLS`, e.g. ``"spread:0.5"``, ``"ssc:1"``
    (None or ``""`` → None)."""
    if not text:
        return None
    kind, sep, frac = text.partition(":")
    try:
        value = float(frac)
    except ValueError:
        value = float("nan")
    if not sep or not np.isfinite(value):
        raise ValueError(f"control must look like KIND:FRACTION with KIND in {CONTROLS}, e.g. 'ssc:1', got {text!r}")
    return check_control((kind.strip().lower(), value))


def check_control(control: Control) -> Control:
    """``control`` validated: a name in :data:`CONTROLS` and a fraction in (0, 1]."""
    kind, frac = control
    kind = str(kind).lower()
    if kind not in CONTROLS:
        raise ValueError(f"unknown control {kind!r}; choose from {CONTROLS}")
    frac = float(frac)
    if not 0.0 < frac <= 1.0:
        raise ValueError(f"control fraction must be in (0, 1], got {frac}")
    return kind, frac


def apply_control(keypoints: Sequence[cv2.KeyPoint], descriptors: Optional[np.ndarray], control: Control,
                  rng: np.random.Generator, n_bare: Optional[int] = None
                  ) -> Tuple[List[cv2.KeyPoint], Optional[np.ndarray]]:
    """Keep ``keep_count(f, n)`` of the keypoints (and their descriptor rows) by the control's
    selection, in their original order; ``n`` is ``n_bare`` when the keypoints are
    over-detected candidates (:class:`pixer_cv.overdetect.OverDetector`: the control then
    draws from the same candidates as PIXER and returns the same count), else their number."""
    kind, frac = check_control(control)
    n = len(keypoints)
    n_keep = keep_count(frac, n if n_bare is None else int(n_bare))
    if n == 0 or n_keep >= n:
        return list(keypoints), descriptors
    pts = cv2.KeyPoint_convert(list(keypoints)).reshape(-1, 2).astype(np.float64)
    resp = np.asarray([kp.response for kp in keypoints], dtype=np.float64)
    idx = select(kind, pts, resp, n_keep, rng)
    kept = [keypoints[i] for i in idx]
    return kept, (descriptors[idx] if descriptors is not None else None)
