"""Table-I runner: the bare detector vs wrap()'s default vs PIXER vs equal-count controls, per
sequence × detector.

For each sequence and detector the variants are run, each for ``seeds`` seeds, and the
median of every metric over seeds is reported:

``baseline``  the plain detector;
``default``   ``make_detector(name, True)``: ``pixer_cv.wrap`` with the table's policy (wrap()'s
              default, ``auto``, unless a policy, thresholds or weights were given);
``pixer``     ``make_detector(name, "pixer")``: PIXER's learned choice
              (:func:`pixer_cv.policies.pixer`; with weights, PIXER of those weights);
``random``    the plain detector keeping a random fraction ``r`` of each frame's keypoints;
``response``  the plain detector keeping the top fraction ``r`` by response;
``spread``    the plain detector keeping a fraction ``r`` ranked by response and spread over a
              32-px grid (the fair control for the ``spread`` policies: the same selection
              without the network);
``ssc``, ``quadtree``  the same fraction by response, spread by square covering / ORB-SLAM's
              quadtree (:mod:`pixer_cv.eval.controls`; every name of its ``CONTROLS`` is a variant);

where ``r = KP_mean(wrapped) / KP_mean(baseline)`` (median over seeds, clipped to 1; the
wrapped variant is ``default`` when run, else ``pixer``) so the controls match its keypoint
count. When its policy over-detects (``pool`` > 1, the count-preserving policies), the controls
choose from the same over-detected candidates (:class:`pixer_cv.overdetect.OverDetector`) and
``r`` is a fraction of the bare count. Seeds drive RANSAC and the random control.
Detection is deterministic, so it runs once per detector and variant and is replayed for the
other seeds and the controls (:mod:`pixer_cv.eval.replay`; frame times still include the
recorded detection time).
"""
from __future__ import annotations

import csv
import functools
from collections.abc import Sequence as Seq
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Tuple, Union

from ..policies import Policy
from ..protocols import Feature2DLike
from .controls import CONTROLS
from .core import DEFAULT_ESTIMATOR, Control, VOConfig, VOResult
from .frontends import FRONTENDS, RunOptions
from .klt import KLTOptions
from .replay import DetectionMemo, RecordingDetector
from .report import md_table, median, write_text_atomic
from .vo import MatchCache

if TYPE_CHECKING:  # annotations only
    from ..data.sequences import Sequence
    from ..runtime.pixer import Pixer

Recording = Union[RecordingDetector, DetectionMemo]
"""A front-end's recorded detections of one row, replayed for the other seeds and controls."""

MakeDetector = Callable[[str, Union[bool, str]], Feature2DLike]
"""``make(name, wrapped)``: the detector of a table row — bare (False), wrapped with the table's
policy (True: ``wrap()``'s default unless one was given) or wrapped with the policy a text
names (``"pixer"``: PIXER's learned choice)."""

# (CSV key, Markdown header)
COLUMNS = (
    ("sequence", "sequence"),
    ("detector", "detector"),
    ("variant", "variant"),
    ("rmse_m", "RMSE m"),
    ("rpe_rot_deg", "RPE rot deg"),
    ("rpe_dir_deg", "RPE dir deg"),
    ("frame_ms_median", "frame ms median"),
    ("kp_mean", "KP_mean"),
    ("kp_reduction_pct", "KP reduction %"),
)

VARIANTS = ("baseline", "default", "pixer") + CONTROLS
"""Every variant ``table`` can run: the bare detector (``baseline``), ``wrap()`` with the table's
policy (``default``: wrap()'s default, ``auto``, unless a policy or weights were given), PIXER's
learned choice (``pixer``, :func:`pixer_cv.policies.pixer`) and each equal-count control."""

WRAPPED = {"default": True, "pixer": "pixer"}
"""What each wrapped variant asks ``make_detector`` for (:data:`MakeDetector`)."""

DEFAULT_VARIANTS = ("baseline", "default", "pixer", "random", "response", "spread")
""":func:`run_table`'s (and the demo's) default: the controls before issue #40 (add ``ssc``,
``quadtree`` by naming them)."""

TABLE_I = ("baseline", "pixer", "random", "response")
"""The variants of the paper's Table I plus the two equal-count controls the VO issue asks for
(the default of ``pixer-cv table``; add ``spread`` with ``--variants``)."""


def default_make_detector(
    name: str,
    pixer: Union[bool, str],
    *,
    p_t: Optional[float] = None,
    sigma_t: Optional[float] = None,
    policy: Optional[str] = None,
    weights: Optional[str] = None,
    backend: str = "auto",
    model: Optional["Pixer"] = None,
) -> Feature2DLike:
    """``pixer_cv.features.create(name)``: bare when ``pixer`` is False, wrapped with
    ``pixer_cv.wrap`` when True (with ``p_t`` / ``sigma_t`` / ``policy`` when given: wrap()'s
    default otherwise), wrapped with the policy text ``pixer`` names when it is a str (e.g.
    ``"pixer"``: PIXER's learned choice; it replaces ``policy`` and the thresholds).

    The model is ``model`` (a :class:`pixer_cv.Pixer`) when given, else
    ``Pixer.load(weights, backend=backend)`` when weights or a backend are given (loaded per
    call, ~20 ms — no cache: a table's process-pool workers each load their own); otherwise
    none is passed and ``wrap`` loads the shipped weights only if the policy reads the maps.
    ``policy`` is a policy text (:func:`pixer_cv.policies.parse_policy`, e.g. ``"spread:0.5"``).
    """
    from .. import features

    det = features.create(name)
    if not pixer:
        return det
    import pixer_cv

    kwargs: Dict[str, Any] = {}
    if isinstance(pixer, str):
        kwargs["policy"] = pixer
    else:
        if p_t is not None:
            kwargs["p_t"] = p_t
        if sigma_t is not None:
            kwargs["sigma_t"] = sigma_t
        if policy is not None:
            kwargs["policy"] = policy  # text: wrap() reads "auto"/"pixer" with the model (a calibrated one vetoes by utility)
    if model is None and (weights is not None or backend != "auto"):
        model = pixer_cv.Pixer.load(weights, backend=backend)
    return pixer_cv.wrap(det, model=model, **kwargs)


@dataclass
class TableRow:
    """One line of the table (medians over seeds)."""

    sequence: str
    detector: str
    variant: str
    rmse_m: float
    rpe_rot_deg: float
    rpe_dir_deg: float
    frame_ms_median: float
    kp_mean: float
    kp_reduction_pct: float
    keep_ratio: float
    seeds: List[VOResult]

    def as_dict(self) -> Dict[str, Any]:
        return {key: getattr(self, key) for key, _ in COLUMNS}


def _row(seq: str, det: str, variant: str, runs: List[VOResult], kp_base: float, keep: float) -> TableRow:
    kp = median(r.kp_mean for r in runs)
    return TableRow(
        sequence=seq,
        detector=det,
        variant=variant,
        rmse_m=median(r.ate_rmse_m for r in runs),
        rpe_rot_deg=median(r.rpe_rot_deg for r in runs),
        rpe_dir_deg=median(r.rpe_trans_dir_deg for r in runs),
        frame_ms_median=median(r.frame_ms_median for r in runs),
        kp_mean=kp,
        kp_reduction_pct=100.0 * (1.0 - kp / kp_base) if kp_base > 0 else 0.0,
        keep_ratio=keep,
        seeds=runs,
    )




def seed_runs(
    seq: "Sequence",
    name: str,
    make_detector: MakeDetector,
    seeds: int,
    progress: Optional[Callable[[str], Any]],
    options: RunOptions,
    variant: str,
    pixer: Union[bool, str],
    control: Optional[Control] = None,
    recording: Optional[Recording] = None,
) -> Tuple[List[VOResult], Optional[Recording]]:
    """``seeds`` VO runs of one variant with ``options.frontend``; detection runs once and is
    reused after. The returned recording can be passed back for the controls, which choose
    from the same plain detections (or over-detected candidates)."""
    frontend = FRONTENDS.get(options.frontend)
    if options.config.order == "featureness" and not _reads_maps(make_detector, name, pixer):
        # only a row whose policy reads PIXER's maps has per-keypoint featureness to order by
        options = replace(options, config=options.config.with_options(order="none"))
    # the seeds see the same keypoints (except under the random control): match once
    shared: Optional[MatchCache] = None
    if frontend.shares_matches and (control is None or control[0] != "random"):
        shared = {}
    res = []
    for s in range(seeds):
        if progress is not None:
            progress(f"{seq.name} {name} {variant} seed {s}")
        detector, recording = frontend.recorder(lambda: make_detector(name, pixer), recording)
        res.append(frontend.run(seq, detector, options, seed=s, control=control, shared=shared))
        if options.trajectories is not None:
            save_result(options.trajectories, seq, res[-1], name, variant)
    return res, recording


def _reads_maps(make_detector: MakeDetector, name: str, wrapped: Union[bool, str]) -> bool:
    """Whether the row's detector computes PIXER's maps on every call (its policy reads them)."""
    if wrapped is False:
        return False
    policy = getattr(make_detector(name, wrapped), "policy", None)
    return policy is not None and policy.needs_maps()


def save_result(directory: Union[str, Path], seq: "Sequence", result: VOResult, detector: str,
                variant: str) -> None:
    """Write one run's trajectory (and the ground truth once) as KITTI and TUM files."""
    from .trajectory_io import run_name, save_run

    n = len(result.poses)
    save_run(directory, seq.name, seq.timestamps[:n], result.gt_poses, result.poses,
             run_name(detector, variant, result.seed))


def run_table(
    sequences: Seq["Sequence"],
    detectors: Seq[str],
    out_dir: Union[str, Path],
    *,
    make_detector: MakeDetector = default_make_detector,
    seeds: int = 3,
    max_frames: Optional[int] = None,
    variants: Seq[str] = DEFAULT_VARIANTS,
    progress: Optional[Callable[[str], Any]] = None,
    jobs: int = 1,
    estimator: str = DEFAULT_ESTIMATOR,
    order: str = "none",
    frontend: str = "matching",
    klt: Optional[KLTOptions] = None,
    matcher: str = "ratio",
    best_n: int = 0,
    trajectories: Optional[Union[str, Path]] = None,
    executor: Optional[str] = None,
) -> List[TableRow]:
    """Run the comparison and write ``table.md`` and ``table.csv`` into ``out_dir`` (and remove
    the ``table.partial.csv`` of an earlier stopped run; a stopped run writes one).

    Args:
        sequences: paths (anything ``load_sequence`` takes) or loaded Sequences.
        detectors: feature-type names passed to ``make_detector`` (called afresh per run).
        out_dir: output folder (created). seeds: 0..seeds-1 per variant (medians reported).
        max_frames: truncate every sequence.
        variants: subset of :data:`VARIANTS` (the controls need ``baseline`` and a wrapped
            variant, ``default`` or ``pixer``: they keep its count from its candidates).
        progress: called with a short text before every run (``jobs`` > 1: after each block).
        jobs: worker processes (one sequence × detector block each, one inference thread
            each; frame times are measured under that load).
        estimator / order: passed to :func:`~pixer_cv.eval.vo.run_vo` (``order="featureness"``:
            the wrapped variants only).
        frontend: one of :data:`FRONTENDS` (``klt``: the KLT tracker, its seeds also vary the
            start frame; ``order`` must then be ``none``).
        klt: :class:`~pixer_cv.eval.klt.KLTOptions` (default settings when None).
        matcher / best_n: the matching front-end's matcher (:class:`~pixer_cv.eval.core.VOConfig`).
        trajectories: write every run's trajectory and the ground truth here
            (:mod:`pixer_cv.eval.trajectory_io`: ``<sequence>/<detector>_<variant>_seed<k>.kitti|.tum``).
        executor: where the blocks run when ``jobs`` > 1 or the executor is not local:
            ``local`` (default) or ``ray[:ADDRESS]`` (:mod:`pixer_cv.eval.executor`).

    Returns:
        The rows, in output order.
    """
    from ..data.sequences import load_sequence

    _check_variants(variants, seeds)
    config = VOConfig(estimator=estimator, order=order, matcher=matcher, best_n=best_n)
    if klt is not None and not isinstance(klt, KLTOptions):
        raise TypeError(f"klt must be KLTOptions, got {type(klt).__name__}")
    options = RunOptions(frontend, config, klt or KLTOptions(),  # validates the combination
                         None if trajectories is None else str(trajectories))
    for variant in (v for v in WRAPPED if v in variants):  # fail fast (e.g. no weights) before the baseline runs
        for name in detectors:
            make_detector(name, WRAPPED[variant])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seqs = [(item if hasattr(item, "image") else load_sequence(item)).head(max_frames) for item in sequences]
    from .executor import Stopped, drop_partial

    try:
        rows = _run_parallel(seqs, detectors, make_detector, seeds, variants, progress, jobs, options, executor)
    except Stopped as stop:  # interrupted, or a block raised: keep the blocks that finished
        partial = out / "table.partial.csv"
        write_csv([r for k in sorted(stop.done) for r in stop.done[k]], partial)
        stop.partial = str(partial)
        raise
    write_csv(rows, out / "table.csv")
    write_markdown(rows, out / "table.md")
    write_seeds(rows, out / "seeds.json")
    drop_partial(out / "table.partial.csv")  # an earlier stopped run's
    return rows


def _check_variants(variants: Seq[str], seeds: int) -> None:
    unknown = set(variants) - set(VARIANTS)
    if unknown:
        raise ValueError(f"unknown variants {sorted(unknown)}; choose from {VARIANTS}")
    if set(CONTROLS) & set(variants) and not ("baseline" in variants and set(WRAPPED) & set(variants)):
        raise ValueError("the controls need the baseline and a wrapped variant, default or pixer "
                         f"(controls: {', '.join(CONTROLS)})")
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")


def _run_parallel(seqs, detectors, make_detector, seeds, variants, progress, jobs,
                  options: RunOptions, executor: Optional[str] = None) -> List[TableRow]:
    """One task per sequence × detector block (:func:`~pixer_cv.eval.executor.run_tasks`):
    with ``jobs`` 1 and the local executor in this process in table order, ``progress`` before
    every run; else on the executor (the local process pool, or Ray), longest first (workers
    take tasks in submission order: less idle tail), ``progress`` after each block. Rows in the
    table's order."""
    from .executor import parse_executor, run_tasks

    parallel = jobs > 1 or parse_executor(executor)[0] != "local"
    blocks = [(seq, name) for seq in seqs for name in detectors]
    inner = None if parallel else progress
    tasks = [([seq], [name], make_detector, seeds, variants, inner, options) for seq, name in blocks]
    order = sorted(range(len(blocks)), key=lambda i: -block_cost(*blocks[i])) if parallel else None
    tick = None
    if parallel and progress is not None:
        tick = lambda i: progress(f"{blocks[i][0].name} {blocks[i][1]} done")  # noqa: E731
    names = [f"{seq.name} {name}" for seq, name in blocks]
    return [row for block in run_tasks(_run_blocks, tasks, jobs, executor, tick, order, names)
            for row in block]


def block_cost(seq: "Sequence", name: str) -> float:
    """Scheduling estimate of a sequence × detector block (longest first): its frames, doubled
    for a learned detector (network inference per frame)."""
    from ..features import LEARNED

    return len(seq) * (2.0 if str(name).upper() in LEARNED else 1.0)


def _run_blocks(seqs, detectors, make_detector, seeds, variants, progress,
                options: Optional[RunOptions] = None) -> List[TableRow]:
    options = options or RunOptions()
    rows: List[TableRow] = []
    for seq in seqs:
        for name in detectors:
            runs: Dict[str, List[VOResult]] = {}
            _runs = functools.partial(seed_runs, seq, name, make_detector, seeds, progress, options)
            plain: Optional[Any] = None  # the bare detector's recorded pass
            if "baseline" in variants:
                runs["baseline"], plain = _runs("baseline", False)
            for variant in (v for v in WRAPPED if v in variants):
                runs[variant], _ = _runs(variant, WRAPPED[variant])
            # the controls keep the count of, and draw from the candidates of, the first wrapped variant
            lead = next((v for v in WRAPPED if v in runs), None)
            kp_base = median(r.kp_mean for r in runs["baseline"]) if "baseline" in runs else 0.0
            keep = 1.0
            if lead is not None and kp_base > 0:
                keep = min(1.0, median(r.kp_mean for r in runs[lead]) / kp_base)
            policy = _wrapped_policy(make_detector, name, WRAPPED[lead]) if lead is not None else None
            factor = 1.0 if policy is None else policy.over_detection()
            make_control = make_detector
            if factor > 1.0:  # the controls choose from the same over-detected candidates
                make_control = control_detector(make_detector, name, policy)
                plain = None
            for ctrl in CONTROLS:
                if ctrl in variants:
                    if keep >= 1.0 and factor <= 1.0 and "baseline" in runs:
                        runs[ctrl] = runs["baseline"]  # keeping everything is the baseline
                        continue
                    runs[ctrl], plain = seed_runs(seq, name, make_control, seeds, progress,
                                                  options, ctrl, False, (ctrl, keep), plain)
            for variant in VARIANTS:
                if variant in runs:
                    rows.append(_row(seq.name, name, variant, runs[variant], kp_base, keep))
    return rows


def control_detector(make_detector: MakeDetector, name: str,
                     policy: Optional[Policy] = None) -> MakeDetector:
    """What the equal-count controls run on: the plain detector, over-detecting by the
    wrapped detector's pool factor (widening short caps as it does) when its policy
    over-detects — the same candidates PIXER chooses from. ``policy``: the wrapped detector's,
    when the caller already has it."""
    policy = policy if policy is not None else _wrapped_policy(make_detector, name)
    factor = 1.0 if policy is None else policy.over_detection()
    if factor <= 1.0:
        return make_detector
    return functools.partial(_candidates, make_detector, factor, policy.widens())


def _wrapped_policy(make_detector: MakeDetector, name: str,
                    wrapped: Union[bool, str] = True) -> Optional[Policy]:
    """The policy of ``make_detector(name, wrapped)`` (None when it has none)."""
    return getattr(make_detector(name, wrapped), "policy", None)


def _candidates(make_detector: MakeDetector, factor: float, widen: bool, name: str,
                pixer: bool) -> Feature2DLike:
    """The plain detector over-detecting by ``factor`` (widening short caps when the wrapped
    policy does): what the controls choose from."""
    from ..overdetect import OverDetector

    return OverDetector(make_detector(name, False), factor, widen)


def write_seeds(rows: Seq[TableRow], path: Union[str, Path]) -> None:
    """Every run's scalar summary (per row, per seed) as JSON: the medians of ``table.csv``
    come from these, and per-seed checks (e.g. "no seed breaks") need them."""
    import json

    data = [{"sequence": r.sequence, "detector": r.detector, "variant": r.variant,
             "keep_ratio": r.keep_ratio, "seeds": [run.summary() for run in r.seeds]} for r in rows]
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def write_csv(rows: Seq[TableRow], path: Union[str, Path]) -> None:
    """Write rows with the :data:`COLUMNS` keys (plus ``keep_ratio`` and ``seeds``), atomically
    (:func:`~pixer_cv.eval.report.write_text_atomic`: a Ctrl-C never leaves half a table)."""
    import io

    keys = [k for k, _ in COLUMNS] + ["keep_ratio", "seeds"]
    fh = io.StringIO(newline="")
    w = csv.DictWriter(fh, fieldnames=keys)
    w.writeheader()
    for r in rows:
        d = r.as_dict()
        d["keep_ratio"] = r.keep_ratio
        d["seeds"] = len(r.seeds)
        w.writerow(d)
    write_text_atomic(path, fh.getvalue())


def write_markdown(rows: Seq[TableRow], path: Union[str, Path]) -> None:
    """Write a Markdown table with the :data:`COLUMNS` headers."""
    lines = md_table([h for _, h in COLUMNS], ([r.as_dict()[k] for k, _ in COLUMNS] for r in rows))
    n_seeds = max((len(r.seeds) for r in rows), default=0)
    lines.append("")
    lines.append(
        f"Medians over {n_seeds} seed(s). `default`: wrap()'s default; `pixer`: PIXER's learned "
        "choice. Controls keep the wrapped detector's keypoint fraction "
        "(KP_mean default / baseline) per frame: `random` uniformly, `response` by detector response, "
        "`spread` by response over a 32-px grid, `ssc` / `quadtree` by response spread by square "
        "covering / ORB-SLAM's quadtree."
    )
    write_text_atomic(path, "\n".join(lines) + "\n")
