"""The per-frame cache of the pair-by-pair evaluations (``pose-quality``, ``match-quality``).

A frame is read by every pair it belongs to; computing it (detection, the network, the
selections) is the expensive part. :class:`FrameCache` computes each frame once, at its first
read, and keeps it exactly until the last pair that reads it has — for any step, stride, gap
or pair order (an LRU sized from the pairs' gaps evicts a frame before its second pair when
the pairs do not come in the shape it assumed). Its own module: both evaluations use it and
``pose_quality`` imports ``match_quality``.
"""
from __future__ import annotations

from collections import Counter
from typing import Callable, Dict, Generic, Sequence, Tuple, TypeVar

T = TypeVar("T")


class FrameCache(Generic[T]):
    """``frames(i)``: ``fn(i)``, computed once for any step and stride — kept until the last of
    ``pairs`` that reads it has (``computed`` counts the computations). Reading a frame more
    often than ``pairs`` says is a KeyError (the plan and the loop disagree)."""

    def __init__(self, fn: Callable[[int], T], pairs: Sequence[Tuple[int, int]]) -> None:
        self.fn = fn
        self.uses_left = Counter(int(f) for pair in pairs for f in pair)
        self.cache: Dict[int, T] = {}
        self.computed = 0

    def __call__(self, i: int) -> T:
        i = int(i)
        if self.uses_left[i] <= 0:
            raise KeyError(f"frame {i} is read by no remaining pair")
        if i not in self.cache:
            self.cache[i] = self.fn(i)
            self.computed += 1
        out = self.cache[i]
        self.uses_left[i] -= 1
        if self.uses_left[i] == 0:
            del self.cache[i]
        return out
