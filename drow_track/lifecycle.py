"""Track lifecycle: tentative -> confirmed -> coasting -> deleted.

Confirmation by LLR score (L >= confirm_score) or M of N hits; no minimum speed. (A hit by a
detection scored at least `confirm_detection_score` confirms at once: `Tracker._assign`.) Deletion by
score drop below the track's maximum, by time since the last hit (mature tracks coast longer)
and by position-covariance growth.

Time, not the number of scans, bounds coasting: `stale` deletes what has been unseen too long
before the next scan is predicted (a long gap cannot revive a track nor blow up a covariance),
and `count_gap` books the scans a gap lost as misses, so counters follow elapsed time.
"""

from __future__ import annotations

import numpy as np

from .config import LifecycleConfig
from .hypotheses import Leaves
from .types import TrackStatus


def _popcount(bits: np.ndarray) -> np.ndarray:
    out = np.zeros(len(bits), dtype=np.int64)
    b = bits.copy()
    while b.any():
        out += b & 1
        b >>= 1
    return out


def confirm(leaves: Leaves, cfg: LifecycleConfig) -> None:
    """Mark leaves confirmed once the score (or the M-of-N hit window) says so; stays confirmed."""
    if cfg.confirm_mode == "score":
        now = leaves.score >= cfg.confirm_score
    else:
        now = _popcount(leaves.hit_bits & ((1 << cfg.confirm_n) - 1)) >= cfg.confirm_m
    leaves.confirmed |= now


def max_position_std(P: np.ndarray) -> np.ndarray:
    """sqrt of the largest eigenvalue of each 2x2 position block of P (h, 4, 4)."""
    a, b, d = P[:, 0, 0], P[:, 0, 1], P[:, 1, 1]
    lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    return np.sqrt(lam)


def tentative_coast_s(cfg: LifecycleConfig, period_s: float | None = None) -> float:
    """How long (s) a tentative track may go unseen: `coast_tentative_s`, set in scans of the
    nominal period (`scan_period_s`), stretched to the same number of scans of a slower laser
    (`period_s`: the slowest measured period, `Tracker.scan_period`), never shortened. At 7.5 Hz
    the 13-Hz 0.25 s is less than two scans, so one missed scan would delete every tentative
    track; the confirmed tracks' coast times are times (how long an object may stay hidden)."""
    if period_s is None or not period_s > cfg.scan_period_s:
        return cfg.coast_tentative_s
    return cfg.coast_tentative_s * period_s / cfg.scan_period_s


def coast_limit(leaves: Leaves, cfg: LifecycleConfig, period_s: float | None = None
                ) -> np.ndarray:
    """Longest time (s) each leaf may go unseen: tentative (`tentative_coast_s` at `period_s`),
    young confirmed, mature confirmed; a confirmed track never less than a tentative one (below
    ~5 Hz the stretched tentative time passes `coast_young_s`)."""
    tentative = tentative_coast_s(cfg, period_s)
    young = max(cfg.coast_young_s, tentative)
    mature = max(cfg.coast_mature_s, young)
    confirmed = np.where(leaves.hits >= cfg.mature_hits, mature, young)
    return np.where(leaves.confirmed, confirmed, tentative)


def stale(leaves: Leaves, stamp: float, cfg: LifecycleConfig, period_s: float | None = None
          ) -> np.ndarray:
    """Leaves unseen for longer than their coast limit at `stamp` (an overflowing gap is inf:
    stale); `period_s` as `coast_limit`."""
    with np.errstate(over="ignore"):
        unseen = stamp - leaves.last_hit
    return unseen > coast_limit(leaves, cfg, period_s)


def gap_scans(dt: float, period: float) -> int:
    """Scans lost in a gap dt: round(dt / period) - 1, at least 0, at most 1000 (`period`: the
    tracker's, `Tracker.gap_period`).

    The bound keeps the count finite for any dt; a gap that long has deleted every track anyway.
    """
    if not dt > 1.5 * period:  # also for NaN
        return 0
    return int(min(round(min(dt, 1e6) / period) - 1, 1000))


def count_gap(leaves: Leaves, n: int) -> None:
    """Book n lost scans in the counters: misses and age grow by n.

    No scan means no evidence either way, so the LLR score and the M-of-N hit window (both
    evidence, per scan received) stay; time-based coasting (`stale`) does the deleting.
    """
    if n <= 0 or len(leaves) == 0:
        return
    leaves.misses = leaves.misses + n
    leaves.age = leaves.age + n


def dead(leaves: Leaves, P: np.ndarray, stamp: float, cfg: LifecycleConfig,
         period_s: float | None = None) -> np.ndarray:
    """Which leaves are deleted now (P: combined covariances (h, 4, 4); `period_s` as
    `coast_limit`)."""
    drop = leaves.max_score - leaves.score
    by_score = np.where(
        leaves.confirmed, drop > cfg.confirmed_score_drop, drop > cfg.tentative_score_drop
    )
    by_time = stale(leaves, stamp, cfg, period_s)
    by_cov = max_position_std(P) > cfg.max_position_std
    return by_score | by_time | by_cov


def status(leaves: Leaves) -> list[TrackStatus]:
    """TrackStatus of each leaf: tentative, confirmed, or coasting (confirmed, missed this scan)."""
    names = (TrackStatus.TENTATIVE, TrackStatus.CONFIRMED, TrackStatus.COASTING)
    code = leaves.confirmed.astype(np.int64) * (1 + leaves.missed_now)
    return [names[c] for c in code.tolist()]
