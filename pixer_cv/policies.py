"""Policies: how P and U become "keep" decisions. Three public ones (:data:`POLICIES`):

* ``fixed:p_t,sigma_t`` — the paper's Eq. 1, an **area** rule: F = (P ≥ p_t) ∧ (U ≤ σ_t);
* ``area-keep:keep,by`` — an **area** rule: the fraction ``keep`` of the image with the lowest U
  (``by=uncertainty``) or the highest S (``by=score``);
* ``spread:...`` — a **keypoint** rule, the spread selection: over-detect by ``pool``, optionally
  veto the lowest-S candidates, take the target count (a fraction of the bare count, or a count)
  ranked by S or by the detector's response and spread over the image by a ``layout``
  (:mod:`pixer_cv.spreads`: round-robin over 32-px cells — or cells that adapt to the count,
  ``cell=auto`` —, SSC, or ORB-SLAM's quadtree). It is also the no-learning ``spread``
  control (``rank=response``) and a budget (``spread:1000``).

An area rule makes F (``mask(prob, unc)`` → uint8, 255 keep), which ``wrap`` passes to the
detector as its mask or filters by. A keypoint rule chooses among detected keypoints
(``select(...)`` → indices); its F is all-keep — it decides *which* keypoints, not *where*.

Featureness score of a pixel: S = P·(1 − U) (high probability, low uncertainty).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

from .registry import Registry
from .spreads import LAYOUTS, auto_cell, spread_select  # noqa: F401  (spread_select: re-exported)

if TYPE_CHECKING:  # annotations only
    from .runtime.pixer import Featureness, Pixer


def keep_count(fraction: float, n: int) -> int:
    """``⌊fraction · n + ½⌋``: how many of ``n`` a fraction keeps (halves up: 7 × 0.5 → 4) —
    the one rounding of every count-keeping rule (:class:`Spread`, the evaluation's controls)."""
    return int(math.floor(float(fraction) * int(n) + 0.5))


def featureness_score(prob: np.ndarray, unc: np.ndarray) -> np.ndarray:
    """S = P·(1 − U), float32, same shape as the inputs."""
    return (prob * (1.0 - unc)).astype(np.float32)


def check_threshold(value: float, name: str) -> float:
    """A threshold as float in [0, 1]; TypeError for non-numbers (bool included), ValueError
    outside [0, 1] or NaN."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a number in [0, 1], got {type(value).__name__}")
    value = float(value)
    if not 0.0 <= value <= 1.0:  # also rejects NaN
        raise ValueError(f"{name} must be in [0, 1], got {value}")
    return value


def check_by(by: str) -> None:
    if by not in ("uncertainty", "score"):
        raise ValueError(f"by must be 'uncertainty' or 'score', got {by!r}")


def check_field_types(policy: "Policy") -> None:
    """TypeError unless every field of the dataclass ``policy`` has its default's type: an
    int field an integer (``Spread(n=2.5)`` is refused), a float field a real number
    (``AreaKeep(keep="0.5")`` is refused), a str field a str; bools are never numbers."""
    for f in fields(policy):
        value, default = getattr(policy, f.name), f.default
        if isinstance(default, str):
            ok = isinstance(value, str)
        elif isinstance(default, bool):
            ok = isinstance(value, (bool, np.bool_))
        elif isinstance(default, int):
            ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
        else:
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
        if not ok:
            kind = {str: "str", bool: "bool", int: "an integer"}.get(type(default), "a number")
            raise TypeError(f"{type(policy).__name__}.{f.name} must be {kind}, got "
                            f"{type(value).__name__} {value!r}")


def check_fraction(value: float, name: str) -> float:
    value = float(value)
    if not 0.0 < value <= 1.0:
        raise ValueError(f"{name} must be in (0, 1], got {value}")
    return value


class Policy:
    """Base: keeps everything. Subclasses override ``mask`` and/or ``select``."""

    name = "all"

    def mask(self, prob: np.ndarray, unc: np.ndarray) -> np.ndarray:
        return np.full(prob.shape, 255, np.uint8)

    def keeps_bare_count(self) -> bool:
        """Whether the policy returns the bare detector's count (nothing to choose without
        over-detection)."""
        return False

    def over_detection(self) -> float:
        """The over-detection factor applied before :meth:`select` (:mod:`pixer_cv.overdetect`):
        1 = the bare detector's keypoints. Only a keypoint rule with a ``pool`` over-detects."""
        return float(getattr(self, "pool", 1.0)) if self.selects() else 1.0

    def widens(self) -> bool:
        """Whether a cap the image does not reach is widened by a lowered threshold on the
        widened twin (:class:`pixer_cv.overdetect.Knob` ``widen``): only for the utility veto of a
        calibrated model — the S-ranked default keeps the pool it was measured with (widened,
        it lost ATE on 7-Scenes SIFT: 1.56 × bare)."""
        return False

    def needs_utility(self) -> bool:
        """Whether :meth:`select` reads the utility map (``utility_at``)."""
        return False

    def select(self, points: np.ndarray, prob_at: np.ndarray, unc_at: np.ndarray,
               responses: np.ndarray, shape: tuple, n_bare: Optional[int] = None,
               utility_at: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
        """Indices (sorted ascending) of keypoints to keep, or None for all.

        Args:
            points: (M, 2) float64 candidate positions (x, y); prob_at / unc_at: (M,) P and U
                there; responses: (M,) detector responses; shape: (H, W) of the image.
            n_bare: how many keypoints the bare detector returns on this image (M when the
                candidates are its own output, more candidates when over-detected).
            utility_at: (M,) keypoint utility (issue #27) when :meth:`needs_utility`.
        """
        return None

    def target(self, n_bare: int) -> int:
        """How many keypoints the policy returns when the bare detector returns ``n_bare``
        (area policies: unknown in advance, reported as ``n_bare``)."""
        return int(n_bare)

    def needs_maps(self) -> bool:
        """Whether the policy reads P/U (a policy that does not skips the network)."""
        return True

    @classmethod
    def makes_mask(cls) -> bool:
        """Whether the policy works at area level (overrides :meth:`mask`, needs full maps)."""
        return cls.mask is not Policy.mask

    @classmethod
    def selects(cls) -> bool:
        """Whether the policy works at keypoint level (overrides :meth:`select`)."""
        return cls.select is not Policy.select


@dataclass(frozen=True)
class Fixed(Policy):
    """The paper's Eq. 1: F = (P ≥ p_t) ∧ (U ≤ σ_t)."""

    p_t: float = 0.0
    sigma_t: float = 0.10
    name = "fixed"

    def __post_init__(self) -> None:
        for n in ("p_t", "sigma_t"):
            object.__setattr__(self, n, check_threshold(getattr(self, n), n))

    def mask(self, prob, unc):
        return ((prob >= self.p_t) & (unc <= self.sigma_t)).astype(np.uint8) * np.uint8(255)


@dataclass(frozen=True)
class AreaKeep(Policy):
    """Keep the fraction ``keep`` of the image area with the lowest U (``by="uncertainty"``)
    or the highest S = P·(1−U) (``by="score"``): a per-image quantile threshold."""

    keep: float = 0.7
    by: str = "uncertainty"
    name = "area-keep"

    def __post_init__(self) -> None:
        check_field_types(self)
        check_fraction(self.keep, "keep")
        check_by(self.by)

    def mask(self, prob, unc):
        if self.keep >= 1.0:
            return super().mask(prob, unc)
        if self.by == "uncertainty":
            return (unc <= np.quantile(unc, self.keep)).astype(np.uint8) * np.uint8(255)
        s = featureness_score(prob, unc)
        return (s >= np.quantile(s, 1.0 - self.keep)).astype(np.uint8) * np.uint8(255)


@dataclass(frozen=True)
class Spread(Policy):
    """The spread selection: over-detect, optionally veto the least useful, then take the
    target count by a rank key, spread over the image by ``layout`` (:mod:`pixer_cv.spreads`:
    by default round-robin over ``cell``-px cells, :func:`spread_select`).

    Attributes:
        keep: target as a fraction of the bare detector's count (1.0 = the count the client
            configured; 0.5 = the paper's fewer-keypoints mode). Ignored when ``n`` > 0.
        n: an absolute target count (a budget), 0 = use ``keep``.
        pool: over-detection factor (:mod:`pixer_cv.overdetect`): the detector is asked for
            about ``pool`` × its configured count and the target is chosen from those
            candidates (1 = choose from the bare detector's own keypoints).
        rank: ``"score"`` (PIXER's S = P·(1−U), ties by response), ``"response"`` (the
            detector's own; ties by S where S is computed — a veto — else in the detector's
            order) or ``"utility"`` (the utility head's map, ties by
            response: weights with a utility head); with ``rank="response"`` and ``veto=0``
            this is the no-learning ``spread`` control (the network is not run).
        veto: fraction of the candidates with the lowest ``veto_by`` excluded before ranking
            (never so many that fewer than the target remain).
        veto_by: ``"score"`` (S) or ``"utility"`` (the utility head's map, issue #27: needs
            weights with a utility head) — what the veto removes the lowest of.
        cell: grid cell size in pixels; 0 (text ``cell=auto``) = the cell that adapts to the
            count, ⌊√(H·W / target)⌋ (:func:`pixer_cv.spreads.auto_cell`), also for ``veto_in=cell``.
        min_cell: with ``cell=auto``, the smallest cell the count may adapt to: the cell is
            max(``min_cell``, ⌊√(H·W / target)⌋) (issue #46: ``min_cell=32`` is the 32-px grid
            at full count and the count-adaptive grid at low budgets); 0 = no bound. Must be 0
            with a fixed ``cell``.
        layout: how the ranked candidates are spread (:data:`pixer_cv.spreads.LAYOUTS`):
            ``"grid"`` (the cells), ``"ssc"`` (square covering) or ``"quadtree"`` (ORB-SLAM's);
            with ``rank="response"`` and no veto, ``ssc`` / ``quadtree`` are the controls of
            those names.
        floor: never return fewer than ``min(floor, n_bare)`` (a fewer-keypoints mode that
            leaves sparse frames alone); 0 = no floor.
        veto_in: ``"image"`` (the lowest ``veto`` fraction of all candidates) or ``"cell"``
            (the lowest fraction of each grid cell's candidates, never a cell's last one:
            :func:`cell_veto`) — a veto inside the grid never empties a region.

    Returned keypoints keep the detector's order.
    """

    keep: float = 1.0
    n: int = 0
    pool: float = 1.5
    rank: str = "score"
    veto: float = 0.0
    cell: int = 32
    floor: int = 0
    veto_by: str = "score"
    veto_in: str = "image"
    layout: str = "grid"
    min_cell: int = 0
    name = "spread"
    aliases = {"cell": {"auto": 0}}
    """Words the text form accepts for a field's number (``cell=auto`` is ``cell=0``)."""

    def __post_init__(self) -> None:
        check_field_types(self)
        check_fraction(self.keep, "keep")
        if int(self.n) < 0 or int(self.cell) < 0 or int(self.floor) < 0:
            raise ValueError(f"n, floor and cell must be ≥ 0 (cell 0 = auto), got n={self.n}, "
                             f"floor={self.floor}, cell={self.cell}")
        if int(self.min_cell) < 0 or (int(self.min_cell) > 0 and int(self.cell) > 0):
            raise ValueError(f"min_cell bounds cell=auto from below: it must be ≥ 0 and needs "
                             f"cell=auto, got min_cell={self.min_cell}, cell={self.cell}")
        if not 1.0 <= float(self.pool) <= 10.0:
            raise ValueError(f"pool (over-detection factor) must be in [1, 10], got {self.pool}")
        if self.rank not in RANK_KEYS:
            raise ValueError(f"rank must be one of {RANK_KEYS}, got {self.rank!r}")
        if not 0.0 <= float(self.veto) < 1.0:
            raise ValueError(f"veto must be in [0, 1), got {self.veto}")
        if self.veto_by not in VETO_KEYS:
            raise ValueError(f"veto_by must be one of {VETO_KEYS}, got {self.veto_by!r}")
        if self.veto_in not in VETO_SCOPES:
            raise ValueError(f"veto_in must be one of {VETO_SCOPES}, got {self.veto_in!r}")
        if self.layout not in LAYOUTS or self.layout != self.layout.lower():
            raise ValueError(f"layout must be one of {', '.join(n.lower() for n in LAYOUTS.names())}, "
                             f"got {self.layout!r}")

    def target(self, n_bare: int) -> int:
        n_bare = int(n_bare)
        if int(self.n) > 0:
            k = min(int(self.n), n_bare)
        else:
            k = keep_count(self.keep, n_bare)
        return max(k, min(int(self.floor), n_bare))

    def needs_maps(self) -> bool:
        return self.rank in ("score", "utility") or float(self.veto) > 0

    def cell_for(self, shape: tuple, k: int) -> int:
        """The grid cell (px) for a target of ``k`` on an image of ``shape`` (H, W): ``cell``,
        or with ``cell=auto`` max(``min_cell``, :func:`~pixer_cv.spreads.auto_cell`)."""
        if int(self.cell) > 0:
            return int(self.cell)
        return max(int(self.min_cell), auto_cell(shape, max(int(k), 1)))

    def keeps_bare_count(self) -> bool:
        return int(self.n) == 0 and float(self.keep) == 1.0

    def needs_utility(self) -> bool:
        return (float(self.veto) > 0 and self.veto_by == "utility") or self.rank == "utility"

    def widens(self) -> bool:
        """Only the image-wide utility veto (issue #28) widens short caps."""
        return float(self.veto) > 0 and self.veto_by == "utility" and self.veto_in == "image"

    def select(self, points, prob_at, unc_at, responses, shape, n_bare=None, utility_at=None):
        m = len(points)
        k = min(self.target(m if n_bare is None else n_bare), m)
        if k >= m:
            return None
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        resp = np.asarray(responses, np.float64).reshape(-1)
        cell = self.cell_for(shape, k)
        allowed = np.arange(m)
        s = None
        if self.needs_maps():
            s = featureness_score(np.asarray(prob_at), np.asarray(unc_at)).astype(np.float64)
        util = None
        if self.needs_utility():
            if utility_at is None:
                raise ValueError(f"{self!r} needs the utility map (weights with a utility head)")
            util = np.asarray(utility_at, np.float64).reshape(-1)
        if float(self.veto) > 0:
            bad = util if self.veto_by == "utility" else s
            if self.veto_in == "cell":
                allowed = cell_veto(pts, bad, resp, float(self.veto), cell, k)
            else:
                n_veto = min(int(math.ceil(float(self.veto) * m - 1e-9)), m - k)
                if n_veto > 0:
                    worst_first = np.lexsort((resp, bad))  # lowest first, ties: lowest response
                    allowed = np.sort(worst_first[n_veto:])
        if self.rank == "score":
            key, tie = s[allowed], resp[allowed]
        elif self.rank == "utility":
            key, tie = util[allowed], resp[allowed]
        else:
            key, tie = resp[allowed], (None if s is None else s[allowed])
        chosen = LAYOUTS.get(self.layout)(pts[allowed], key, k, cell, tie)
        return np.sort(allowed[chosen])

    positional_form = "keep|n,pool,rank,veto,cell,floor,veto_by"
    """The positional order of :meth:`positional` (error messages): the first value is ``keep``
    (≤ 1) or ``n`` (an integer > 1)."""

    @classmethod
    def positional(cls, values: list) -> dict:
        """``spread:X`` — X ≤ 1 is ``keep`` (a fraction), an integer > 1 is ``n`` (a count)."""
        out: dict = {}
        if values:
            first = float(values[0])
            if first > 1.0:
                if first != int(first):
                    raise ValueError(f"a count must be an integer, got {values[0]!r}")
                out["n"] = int(first)
            else:
                out["keep"] = first
        for f, v in zip(("pool", "rank", "veto", "cell", "floor", "veto_by"), values[1:]):
            out[f] = v
        if len(values) > 7:
            raise ValueError("too many arguments")
        return out


RANK_KEYS = ("score", "response", "utility")
VETO_KEYS = ("score", "utility")
VETO_SCOPES = ("image", "cell")


def cell_veto(points: np.ndarray, bad: np.ndarray, responses: np.ndarray, fraction: float,
              cell: int, k: int) -> np.ndarray:
    """Indices (sorted) left after vetoing, in every ``cell``-px cell of ``n_c`` candidates, its
    ``min(⌈fraction · n_c⌉, n_c − 1)`` lowest by ``bad`` (ties: the lower response first): a
    cell keeps at least one candidate. When fewer than ``k`` remain, the vetoed ones come back
    best ``bad`` first (ties: higher response) until ``k`` do.

    Args:
        points: (N, 2) float (x, y); bad / responses: (N,) float; fraction in [0, 1); k ≥ 0.
    """
    m = len(points)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    bad, resp = np.asarray(bad, np.float64).reshape(-1), np.asarray(responses, np.float64).reshape(-1)
    cells = (pts[:, 1] // cell).astype(np.int64) * 1_000_003 + (pts[:, 0] // cell).astype(np.int64)
    vetoed = np.zeros(m, bool)
    order = np.lexsort((resp, bad))  # worst first
    for c in np.unique(cells):
        mine = order[cells[order] == c]
        n_veto = min(int(math.ceil(fraction * len(mine) - 1e-9)), len(mine) - 1)
        vetoed[mine[:n_veto]] = True
    short = int(k) - int((~vetoed).sum())
    if short > 0:
        back = [i for i in order[::-1] if vetoed[i]][:short]  # best vetoed first
        vetoed[back] = False
    return np.flatnonzero(~vetoed)


POLICIES: Registry[type] = Registry("policy")
"""The public policies: the paper's thresholds, an area quantile, the grid selection."""
for _cls in (Fixed, AreaKeep, Spread):
    POLICIES.register(_cls.name, _cls)

PolicyLike = Union[Policy, str, None]
"""What ``wrap(policy=...)`` accepts: a :class:`Policy`, its text (:func:`parse_policy`), or
None for the default (:data:`AUTO`)."""


AUTO = "spread:keep=1,pool=1.5,rank=response"
"""The ``auto`` policy (the default of :func:`pixer_cv.wrap`, issue #46): **the count the client
configured, spread over the image, no network**. The detector is asked for about 1.5 × its count
for the call (:mod:`pixer_cv.overdetect`: a raised cap or a lowered threshold on a private twin),
and the bare detector's count on that image is taken from those candidates by the detector's own
response, round-robin over 32-px cells (:class:`Spread`); the returned keypoints keep the
detector's order — the no-learning ``spread`` control of the evaluation.

Chosen by the declared rule of the budget comparison (``results/pose_quality_budgets/``,
``DECLARED.md``, ``DECLARED_46.md``, :mod:`pixer_cv.eval.budget_rule`): no learned ranking of the
same spread candidates beat the best no-learning control in any cell; the cells chose ``spread``
at the client's count and the count-adaptive grid at some low budgets, no declared candidate
served every budget within the declared margin, so the default is the full-count ``ransac``
choice. PIXER's learned choice is :data:`PIXER` (``policy="pixer"``)."""

PIXER = "spread:keep=1,pool=1.5"
"""PIXER's learned choice (``policy="pixer"``; the default before issue #46): the same 1.5 ×
candidates and the bare count, ranked by S = P·(1−U) round-robin over 32-px cells.

Chosen by ``experiments/sweep_count_default.py`` on KITTI 00 frames 0–199 and 7-Scenes
RedKitchen (every 5th frame) — tuned there — under a rule declared before the run
(``results/sweep_count_default/sweep.md``); reported on the held-out checkerboard desk in
``docs/results.md``. Fewer keypoints: ``spread:0.5,pool=1``."""


AUTO_UTILITY = "spread:keep=1,pool=1.5,rank=response,veto=0.2,veto_by=utility"
"""What ``auto`` means for a model with a utility head (``pixer-cv calibrate``, issue #28) whose
card names no policy: over-detect by 1.5 (as :data:`AUTO`), veto the fifth of the candidates
with the lowest utility, rank the rest by the detector's own response over the 32-px grid,
return the bare count — the paper's order (F vetoes, the detector ranks). The veto fraction is
the ``position-prior`` control's (issue #22), the pool :data:`AUTO`'s: fixed before any
calibrated model was measured, not swept."""


def pixer(model: Optional["Pixer"] = None) -> Policy:
    """PIXER's learned choice: :data:`PIXER`; for a ``model`` with a utility head, the policy
    its card names (``meta["utility_head"]["policy"]``) or :data:`AUTO_UTILITY`."""
    if model is not None and getattr(model, "has_utility", False):
        card = (getattr(model, "meta", None) or {}).get("utility_head") or {}
        return parse_policy(str(card.get("policy") or AUTO_UTILITY))
    return parse_policy(PIXER)


def auto(model: Optional["Pixer"] = None) -> Policy:
    """The default policy: :data:`AUTO` (no network) when no model is given; for a model the
    caller chose (``wrap(weights=...)``, ``model=``), :func:`pixer` of it — giving weights
    turns PIXER on."""
    if model is not None:
        return pixer(model)
    return parse_policy(AUTO)


WORDS = ("auto", "pixer")
"""The policy words: ``auto`` (:func:`auto`) and ``pixer`` (:func:`pixer`)."""


def resolve_policy(p_t: Optional[float] = None, sigma_t: Optional[float] = None,
                   policy: PolicyLike = None, *, default: Optional[Policy] = None,
                   model: Optional["Pixer"] = None) -> Policy:
    """The one place where thresholds and policies become a :class:`Policy`.

    Args:
        p_t, sigma_t: the paper's thresholds; giving them selects :class:`Fixed`. ``sigma_t``
            alone takes the paper's p_t = 0; ``p_t`` alone is refused (the paper's σ_t = 0.10
            would keep ~0.05 % of keypoints with the shipped U scale: give both).
        policy: a :class:`Policy` or its text (:func:`parse_policy`).
        default: used when neither is given (:class:`Fixed` ``()`` when None).
        model: the :class:`~pixer_cv.Pixer` the caller chose (None: none chosen): the text
            ``"auto"`` means :func:`auto` of it, ``"pixer"`` :func:`pixer` of it (a calibrated
            model vetoes by its utility).

    Raises:
        ValueError: both thresholds and a policy, or bad values; TypeError: wrong types.
    """
    if isinstance(policy, str):
        word = policy.strip().lower()
        policy = auto(model) if word == "auto" else pixer(model) if word == "pixer" else parse_policy(policy)
    if policy is not None and not isinstance(policy, Policy):
        raise TypeError(f"policy must be a pixer_cv.policies.Policy or its text, got {type(policy).__name__}")
    thresholds = p_t is not None or sigma_t is not None
    if policy is not None and thresholds:
        raise ValueError("give either p_t/sigma_t (the paper's fixed thresholds) or a policy, not both")
    if thresholds:
        if sigma_t is None:  # the paper's σ_t = 0.10 keeps ~0.05 % of keypoints at the shipped U scale
            check_threshold(p_t, "p_t")
            raise ValueError(f"p_t={p_t} was given without sigma_t: give both (the paper's rule is F = "
                             "(P >= p_t) and (U <= sigma_t); sigma_t=1 keeps by P alone; the paper's "
                             "sigma_t=0.10 keeps about 0.05 % of keypoints with the shipped weights)")
        return Fixed(0.0 if p_t is None else check_threshold(p_t, "p_t"), check_threshold(sigma_t, "sigma_t"))
    if policy is not None:
        return policy
    return default if default is not None else Fixed()


def _coerce(cls: type, field_name: str, raw: Any) -> Any:
    """``raw`` (text or number) as the type of ``cls``'s field ``field_name`` (a word of the
    class's ``aliases`` for that field stands for its number)."""
    default = {f.name: f.default for f in fields(cls)}[field_name]
    words = getattr(cls, "aliases", {}).get(field_name, {})
    if isinstance(raw, str) and raw.strip().lower() in words:
        return words[raw.strip().lower()]
    if isinstance(default, bool) or isinstance(default, str):
        return str(raw).strip()
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise ValueError(f"{field_name}={raw!r}: a number expected") from None
    if isinstance(default, int):
        if not math.isfinite(value) or value != int(value):
            raise ValueError(f"{field_name}={raw!r}: an integer expected")
        return int(value)
    return value


def policy_forms() -> str:
    """The accepted policy texts, one per registered policy (for error messages and help)."""
    forms = []
    for name in POLICIES.names():
        cls = POLICIES.get(name)
        args = ",".join(f.name for f in fields(cls))
        args = getattr(cls, "positional_form", args)
        forms.append(f"{cls.name}:{args}")
    return "auto, pixer, " + ", ".join(forms) + " (positional in that order, or name=value)"


def apply_policy(policy: PolicyLike, featureness: "Featureness") -> "Featureness":
    """``featureness`` (a :class:`pixer_cv.Featureness`, maps only) with the keep-mask F of
    ``policy``: an area rule's ``mask(P, U)``; a keypoint rule keeps every pixel (it chooses
    keypoints, not area). The policy layer's one entry for F — the runtime makes maps only.

    Args:
        policy: a :class:`Policy` or its text; None = :class:`Fixed` ``()`` (the paper's rule).
        featureness: maps from :meth:`pixer_cv.Pixer.featureness`.
    """
    policy = resolve_policy(policy=policy)
    if not policy.makes_mask():
        return featureness.with_mask(None, policy)  # all-keep, made only if read
    return featureness.with_mask(policy.mask(featureness.prob, featureness.uncertainty), policy)


def parse_policy(text: str) -> Policy:
    """A policy from its text: ``"auto"``, ``"NAME"``, ``"NAME:v1,v2"`` (field order) or
    ``"NAME:field=value,..."`` — e.g. ``"fixed:0,0.1"``, ``"area-keep:0.5,score"``,
    ``"spread:0.5"`` (keep half), ``"spread:1000"`` (a count), ``"spread:keep=1,pool=2"``.

    Raises:
        TypeError: ``text`` is not a str.
        ValueError: unknown name, a non-integer where a count is expected, an out-of-range
            number, or too many arguments; the message lists the accepted forms.
    """
    if not isinstance(text, str):
        raise TypeError(f"policy text must be a str, got {type(text).__name__}")
    if text.strip().lower() == "auto":
        return parse_policy(AUTO)
    if text.strip().lower() == "pixer":
        return parse_policy(PIXER)
    name, _, args = text.strip().partition(":")
    try:
        cls = POLICIES.get(name.strip())
    except ValueError:
        raise ValueError(f"unknown policy {name!r}; accepted: {policy_forms()}") from None
    parts = [a.strip() for a in args.split(",")] if args.strip() else []
    positional = [p for p in parts if "=" not in p]
    try:
        named: dict = {}
        for key, value in (p.split("=", 1) for p in parts if "=" in p):
            if key.strip() in named:
                raise ValueError(f"{key.strip()} given twice")
            named[key.strip()] = value
        first_named = next((i for i, p in enumerate(parts) if "=" in p), len(parts))
        if len(positional) != first_named:
            raise ValueError("positional arguments must come before name=value ones")
        names = [f.name for f in fields(cls)]
        kwargs: dict = {}
        if hasattr(cls, "positional"):
            kwargs.update(cls.positional(positional))
        else:
            if len(positional) > len(names):
                raise ValueError("too many arguments")
            kwargs.update(zip(names, positional))
        for key, value in named.items():
            key = key.strip()
            if key not in names:
                raise ValueError(f"unknown argument {key!r} (fields: {', '.join(names)})")
            if key in kwargs:
                raise ValueError(f"{key} given twice")
            kwargs[key] = value
        kwargs = {k: _coerce(cls, k, v) for k, v in kwargs.items()}
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bad policy {text!r}: {exc}; accepted: {policy_forms()}") from None
