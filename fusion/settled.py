"""What a laser's scans must keep: its frame and beam geometry, learnt from its scans.

A laser keeps its frame and its beam geometry (count, first angle, increment); a scan that
differs is a faulty or reconfigured driver's and is dropped. Taking the first scan's as the
rule would let one odd first scan condemn every good one after it, so the rule is relearnt
when `RELEARN_AFTER` scans in a row agree with each other and not with it: the odd scans are
dropped, the laser's later scans are not (counted by the caller as `<what>_relearned`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

RELEARN_AFTER = 25
"""Scans in a row that must agree on a new frame or geometry before a laser's is relearnt:
about 2 s of a 13 Hz laser, so a burst of faulty scans shorter than that stays refused while
a laser whose first scan was the odd one loses under 2 s, not the rest of its log (`drow-run`
and `drow-node` alike: the node checks a scan before its pipeline does and, where it relearns,
has the pipeline adopt the new rule at once, `Pipeline.adopt_laser`)."""

V = TypeVar("V")


@dataclass(frozen=True)
class Verdict(Generic[V]):
    """`ok`: the scan keeps its laser's rule (take it); `settled`: that rule, as it stands
    after this scan; `relearned`: the rule it replaced, where this scan made it change."""

    ok: bool
    settled: V
    relearned: V | None = None


class Settled(Generic[V]):
    """Per laser a settled value (frame id, beam geometry) and the streak that may replace it."""

    def __init__(self, same: Callable[[V, V], bool] | None = None,
                 relearn_after: int = RELEARN_AFTER) -> None:
        if relearn_after < 1:
            raise ValueError(f"relearn_after must be >= 1, got {relearn_after}")
        self._same = same or (lambda a, b: a == b)
        self._after = relearn_after
        self._rule: dict[Hashable, V] = {}
        self._streak: dict[Hashable, tuple[V, int]] = {}

    def check(self, laser: Hashable, value: V) -> Verdict[V]:
        """Judge one scan's `value` for `laser` (the first scan's value is the first rule)."""
        rule = self._rule.setdefault(laser, value)
        if self._same(rule, value):
            self._streak.pop(laser, None)
            return Verdict(True, rule)
        prev = self._streak.get(laser)
        n = prev[1] + 1 if prev is not None and self._same(prev[0], value) else 1
        if n >= self._after:
            self._rule[laser] = value
            self._streak.pop(laser, None)
            return Verdict(True, value, rule)
        self._streak[laser] = (value, n)
        return Verdict(False, rule)

    def adopt(self, laser: Hashable, value: V) -> V | None:
        """Make `value` the laser's rule now (a caller that judged the scans itself relearnt
        it); returns the rule it replaced, None where there was none or it was the same."""
        old = self._rule.get(laser)
        self._rule[laser] = value
        self._streak.pop(laser, None)
        return None if old is None or self._same(old, value) else old

    def get(self, laser: Hashable) -> V | None:
        """The laser's settled value (None before its first scan)."""
        return self._rule.get(laser)

    def items(self) -> list[tuple[Hashable, V]]:
        """(laser, settled value) of every laser seen."""
        return list(self._rule.items())
