"""Log-likelihood-ratio track score increments (Blackman's track score) and the reported
track confidence."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .config import AssociationConfig, LifecycleConfig, TrackerConfig
from .types import Track, TrackStatus


def hit_increment(
    loglik: np.ndarray, cfg: AssociationConfig, p_d: np.ndarray | float | None = None
) -> np.ndarray:
    """Delta L for a hit: ln(P_D / lambda_FA) + ln N(z; Hx, S) = ln(P_D/lambda_FA) - (d2 + ln|2 pi S|)/2.

    p_d overrides the configured P_D (per hypothesis, e.g. for occluded tracks).
    """
    p_d = cfg.detection_prob if p_d is None else p_d
    return np.log(np.asarray(p_d) / cfg.clutter_density) + loglik


def class_llr(post: np.ndarray, lik: np.ndarray, forgetting: float = 0.0) -> np.ndarray:
    """Log-likelihood ratio of a detection's class evidence under the track against clutter:
    ln(sum_c p(c) l(c) / mean_c l(c)), batched over rows.

    `post` (n, C): the tracks' class posteriors, mixed with `forgetting` of the uniform as the
    class update does (`classes.update_posterior`), so no class is ever ruled out; `lik` (n, C):
    the detections' class likelihoods. Clutter and a new object take the uniform prior, so a
    detection of the class a track believes in gains evidence, one of another class loses some,
    and a track with a uniform belief gains nothing (feature-aided association: the class is part
    of the measurement, as in classification-aided tracking). Assumed, not derived: that the
    detector's class probabilities act as likelihoods (a uniform training prior) and that clutter's
    class looks uniformly random; real false positives are mostly called persons.
    """
    C = post.shape[-1]
    mixed = (1.0 - forgetting) * post + forgetting / C
    return np.log(np.sum(mixed * lik, axis=-1)) - np.log(np.mean(lik, axis=-1))


def miss_increment(cfg: AssociationConfig, p_d: np.ndarray | float | None = None) -> np.ndarray:
    """Delta L for a miss: ln(1 - P_D P_G)."""
    p_d = cfg.detection_prob if p_d is None else p_d
    return np.log(1.0 - np.asarray(p_d) * cfg.gate_prob)


def birth_score(cfg: AssociationConfig) -> float:
    """Initial score of a track started on one detection: ln(lambda_B / lambda_FA)."""
    return math.log(cfg.birth_density / cfg.clutter_density)


def value(score: np.ndarray) -> np.ndarray:
    """A track's contribution to a global hypothesis' score: max(L, 0).

    A track whose LLR is negative is, in that hypothesis, better explained as false alarms; it
    contributes 0 (its detections are clutter) but stays in the tree so that it can recover.
    """
    return np.maximum(score, 0.0)


def confidence(score: np.ndarray) -> np.ndarray:
    """sigmoid(L) in [0, 1]: a score read as log-odds (the uncalibrated track confidence)."""
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(score, dtype=float)))


def confidence_features(evidence: np.ndarray, hit_now: np.ndarray, last_score: np.ndarray,
                        cfg: LifecycleConfig) -> np.ndarray:
    """(n, 3) features of `ConfidenceConfig.calibration`: E clipped to +-score_cap, h, and
    h logit(s) clipped to +-score_evidence_clip (0 where h is 0 or s is unknown)."""
    e = np.clip(np.asarray(evidence, dtype=float), -cfg.score_cap, cfg.score_cap)
    h = np.asarray(hit_now, dtype=bool)
    s = np.clip(np.asarray(last_score, dtype=float), 1e-9, 1 - 1e-9)
    lo = np.clip(np.log(s) - np.log1p(-s), -cfg.score_evidence_clip, cfg.score_evidence_clip)
    hs = np.where(h & np.isfinite(lo), lo, 0.0)
    return np.stack([e, h.astype(float), hs], axis=-1).reshape(-1, 3)


SEEN_PERIODS = 0.75
"""h of `ConfidenceConfig`: a detection less than this many scan periods ago."""


def seen_now(stamp: float | np.ndarray, last_hit: np.ndarray, period_s: float) -> np.ndarray:
    """h: whether a track took a detection less than `SEEN_PERIODS` scan periods (`period_s`,
    the slowest laser's: `Tracker.scan_period`) before `stamp` (one, or one per track). One
    laser: its latest scan hit the track. Several: another laser's scans in between, less than
    a period later, do not unsee it."""
    since = np.asarray(stamp, dtype=float) - np.asarray(last_hit, dtype=float)
    return np.isfinite(since) & (since < SEEN_PERIODS * period_s)


def published_features(tracks: Sequence[Track], stamp: float | np.ndarray,
                       cfg: TrackerConfig) -> np.ndarray:
    """`confidence_features` of tracks published after the scan at `stamp` (one, or one per
    track), as a tracker
    whose calibration is off (`TrackerConfig.uncalibrated`) reports them: E is the logit of
    their confidence, h comes from their `last_seen` (`seen_now` over `lifecycle.scan_period_s`,
    which on a one-laser log of a period of at least 0.75 of it gives the h of the tracker's
    measured period). What `drow-eval calibrate-tracks` fits on; the tracker computes the same
    from its hypotheses."""
    if cfg.confidence.calibration is not None:
        raise ValueError("published_features needs the tracks of an uncalibrated tracker "
                         "(confidence.calibration null): their confidence is sigmoid(E)")
    if any(t.status not in (TrackStatus.CONFIRMED, TrackStatus.COASTING) for t in tracks):
        raise ValueError("published_features takes confirmed and coasting tracks only")
    p = np.array([t.confidence for t in tracks], dtype=np.float64)
    with np.errstate(divide="ignore"):
        e = np.log(p) - np.log1p(-p)
    hit = seen_now(stamp, np.array([t.last_seen for t in tracks], dtype=np.float64),
                   cfg.lifecycle.scan_period_s)
    last = np.array([t.last_score for t in tracks], dtype=np.float64)
    return confidence_features(e, hit, last, cfg.lifecycle)


def calibrated_confidence(evidence: np.ndarray, hit_now: np.ndarray, last_score: np.ndarray,
                          cfg: TrackerConfig) -> np.ndarray:
    """Reported track confidence (`ConfidenceConfig`): the calibrated probability where the
    configuration has coefficients, else sigmoid(E)."""
    coef = cfg.confidence.calibration
    if coef is None:
        return confidence(evidence)
    return mapped_confidence(confidence_features(evidence, hit_now, last_score, cfg.lifecycle),
                             coef)


def mapped_confidence(x: np.ndarray, coef: Sequence[float]) -> np.ndarray:
    """sigmoid(a E + b h + c h logit(s) + d) of features `x` (n, 3) (`confidence_features`)."""
    return confidence(np.asarray(x) @ np.asarray(coef[:3], dtype=float) + coef[3])
