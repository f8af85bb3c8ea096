"""When refusing scans older than the tracker's time should stop: the clock went back.

A scan stamped before the tracker's time is refused (it would move time back). If one bogus
stamp far ahead (a driver fault, a corrupt log) set that time, every good scan after it would
be refused to the end of the log. So once `BACK_JUMP_AFTER` scans in a row were refused as too
old and their own stamps never went back (several lasers may share one), the clock is taken to have jumped back: the caller
starts again on the new time line (its tracks are gone either way: the bogus step aged them
out), counts it and logs it. Scans merely out of order (interleaved lasers, a late one) do not
come that many in a row.
"""

from __future__ import annotations

BACK_JUMP_AFTER = 25
"""Refused-as-too-old scans in a row, with increasing stamps, that mean the clock went back:
about 2 s of a 13 Hz laser."""


class BackJump:
    """The streak of scans refused as older than the time, and whether it now means a jump."""

    def __init__(self, after: int = BACK_JUMP_AFTER) -> None:
        if after < 1:
            raise ValueError(f"after must be >= 1, got {after}")
        self.after = after
        self._last: float | None = None
        self._n = 0

    def refused(self, stamp: float) -> bool:
        """Book one scan refused as too old; True when it completes a jump (the streak is then
        cleared: the caller takes this scan on the new time line)."""
        # >=: lasers that share stamps refuse the same stamp twice, still one time line
        self._n = self._n + 1 if self._last is not None and stamp >= self._last else 1
        self._last = stamp
        if self._n >= self.after:
            self.clear()
            return True
        return False

    def clear(self) -> None:
        """A scan was taken: no streak."""
        self._last, self._n = None, 0
