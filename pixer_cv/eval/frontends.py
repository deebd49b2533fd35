"""VO front-ends by name: how a front-end runs a detector over a sequence, and how its runs of
one detector share detection (the table's seeds and controls).

A :class:`FrontEnd` has two jobs:

* ``run(sequence, detector, options, *, seed, control, shared)`` → :class:`~pixer_cv.eval.core.VOResult`;
* ``recorder(make, recording)`` → (the detector for one more run, the recording): detection
  is deterministic, so it runs once per detector and variant and is replayed after.

Registered: ``matching`` (:func:`~pixer_cv.eval.vo.run_vo`, descriptor matching: a replay of
``detectAndCompute`` calls in frame order, matches shared by the seeds) and ``klt``
(:func:`~pixer_cv.eval.klt.run_klt_vo`, KLT tracking: detections memoised by frame content,
since it detects only when its tracks run low).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Optional, Tuple

from ..registry import Registry
from .klt import KLTOptions, run_klt_vo
from .replay import DetectionMemo, record_or_replay
from .core import Control, VOConfig, VOResult
from .vo import MatchCache, run_vo

FrontEndName = Literal["matching", "klt"]


@dataclass(frozen=True)
class RunOptions:
    """Everything a front-end run needs besides the sequence and the detector.

    Attributes:
        frontend: a registered :data:`FRONTENDS` name.
        config: the pose core and matcher (:class:`~pixer_cv.eval.core.VOConfig`).
        klt: the KLT tracker's settings (used by ``klt`` only).
        trajectories: a folder every run's trajectory is written to (KITTI and TUM files,
            :mod:`pixer_cv.eval.trajectory_io`), or None.
    """

    frontend: FrontEndName = "matching"
    config: VOConfig = field(default_factory=VOConfig)
    klt: KLTOptions = field(default_factory=KLTOptions)
    trajectories: Optional[str] = None

    def __post_init__(self) -> None:
        FRONTENDS.get(self.frontend)  # unknown names raise, listing the registered ones
        if not isinstance(self.config, VOConfig) or not isinstance(self.klt, KLTOptions):
            raise TypeError("RunOptions needs a VOConfig and KLTOptions")
        if self.frontend == "klt" and self.config.order != "none":
            raise ValueError("the KLT front-end has no correspondence order: use order='none'")


@dataclass(frozen=True)
class FrontEnd:
    """A VO front-end (see the module docstring)."""

    run: Callable[..., VOResult]
    recorder: Callable[[Callable[[], Any], Any], Tuple[Any, Any]]
    shares_matches: bool = False


def _run_matching(sequence: Any, detector: Any, options: RunOptions, *, seed: int,
                  control: Optional[Control], shared: Optional[MatchCache],
                  progress: Optional[Callable[[int], Any]] = None) -> VOResult:
    return run_vo(sequence, detector, options.config, seed=seed, control=control,
                  match_cache=shared, progress=progress)


def _run_klt(sequence: Any, detector: Any, options: RunOptions, *, seed: int,
             control: Optional[Control], shared: Optional[MatchCache],
             progress: Optional[Callable[[int], Any]] = None) -> VOResult:
    return run_klt_vo(sequence, detector, options.config, seed=seed, control=control,
                      options=options.klt, progress=progress)


def _memo(make: Callable[[], Any], recording: Any) -> Tuple[Any, Any]:
    memo = recording if recording is not None else DetectionMemo(make())
    return memo, memo


FRONTENDS: Registry[FrontEnd] = Registry("front-end")
FRONTENDS.register("matching", FrontEnd(_run_matching, record_or_replay, shares_matches=True))
FRONTENDS.register("klt", FrontEnd(_run_klt, _memo))
