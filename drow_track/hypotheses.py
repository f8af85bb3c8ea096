"""Track hypotheses (the leaves of the track trees) held as arrays, and how they branch.

A leaf is one hypothesis about one track (tree, identified by `tid`): its filter state, LLR
score, counters, class posterior and the ids of the detections it used over the last N scans
(`hist`; -1 a miss, -2 not yet born), which the clustering and the N-scan pruning read.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, fields

import numpy as np

from . import classes, scoring
from .config import TrackerConfig
from .motion import MotionModel, combine

NOT_BORN = -2
MISS = -1
HIT_BITS_MASK = (1 << 32) - 1  # the hit window of M-of-N confirmation (confirm_n <= 32)


@dataclass
class Leaves:
    """Struct of arrays, one row per track hypothesis."""

    tid: np.ndarray  # (h,) track (tree) id
    x: np.ndarray  # (h, M, 4) per-model state
    P: np.ndarray  # (h, M, 4, 4) per-model covariance
    mu: np.ndarray  # (h, M) model probabilities
    score: np.ndarray  # (h,) LLR track score L (uncapped: global hypotheses compare sums of it)
    evidence: np.ndarray  # (h,) L clipped above at score_cap, read as existence log-odds
    max_score: np.ndarray  # (h,) max L so far
    hits: np.ndarray  # (h,)
    misses: np.ndarray  # (h,) scans missed, those a gap lost included (`lifecycle.count_gap`)
    age: np.ndarray  # (h,) scans since birth, birth scan and scans a gap lost included
    last_hit: np.ndarray  # (h,) stamp of the last hit
    last_score: np.ndarray  # (h,) detector score of the last detection taken (NaN: not known)
    confirmed: np.ndarray  # (h,) bool
    hit_bits: np.ndarray  # (h,) bit k set: hit k scans ago
    missed_now: np.ndarray  # (h,) bool: the last scan was a miss
    cls: np.ndarray  # (h, C) class posterior
    hist: np.ndarray  # (h, N) detection ids used, oldest first

    def __len__(self) -> int:
        return len(self.tid)

    def take(self, idx: np.ndarray) -> "Leaves":
        """The rows idx, as a new Leaves."""
        return Leaves(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})

    @staticmethod
    def concat(parts: list["Leaves"]) -> "Leaves":
        """Rows of all parts, in order."""
        return Leaves(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Leaves)}
        )

    @staticmethod
    def empty(n_models: int, n_classes: int, n_scan: int) -> "Leaves":
        """No hypotheses."""
        i = np.zeros(0, dtype=np.int64)
        f = np.zeros(0)
        b = np.zeros(0, dtype=bool)
        return Leaves(
            tid=i, x=np.zeros((0, n_models, 4)), P=np.zeros((0, n_models, 4, 4)),
            mu=np.zeros((0, n_models)), score=f, evidence=f, max_score=f, hits=i, misses=i, age=i,
            last_hit=f, last_score=f, confirmed=b, hit_bits=i, missed_now=b,
            cls=np.zeros((0, n_classes)),
            hist=np.zeros((0, n_scan), dtype=np.int64),
        )

    def combined(self) -> tuple[np.ndarray, np.ndarray]:
        """Moment-matched state (h, 4) and covariance (h, 4, 4) over the models."""
        return combine(self.x, self.P, self.mu)


@dataclass(frozen=True)
class PairUpdates:
    """Kalman updates and score gains of every gated (hypothesis, detection) pair."""

    leaf: np.ndarray  # (p,) row in the predicted leaves
    det: np.ndarray  # (p,) detection index
    x: np.ndarray  # (p, M, 4) posterior
    P: np.ndarray  # (p, M, 4, 4)
    mu: np.ndarray  # (p, M)
    gain: np.ndarray  # (p,) hit increment Delta L
    index: np.ndarray  # (h, m) pair number or -1 when not gated


def predict_leaves(leaves: Leaves, motion: MotionModel, dt: float) -> Leaves:
    """All hypotheses predicted to the new stamp; mu becomes the predicted mode probabilities."""
    x, P, cbar = motion.predict(leaves.x, leaves.P, leaves.mu, dt)
    out = Leaves(**{f.name: getattr(leaves, f.name) for f in fields(leaves)})
    out.x, out.P, out.mu = x, P, cbar
    return out


def hypothesise(
    pred: Leaves,
    z: np.ndarray,
    mask: np.ndarray,
    p_d: np.ndarray,
    motion: MotionModel,
    cfg: TrackerConfig,
    score_llr: np.ndarray | None = None,
    det_lik: np.ndarray | None = None,
) -> PairUpdates:
    """Update every gated pair at once: posterior state and Delta L = ln(P_D/lambda_FA) + ln N(z)
    (+ `score_llr` of the detection: its score's log-likelihood ratio of object against clutter,
    `association.score_llr_weight`; a detection is then evidence in proportion to its score;
    + `association.class_llr_weight` times the class term of `scoring.class_llr` where
    `det_lik`, the detections' class likelihoods, is given)."""
    leaf, det = np.nonzero(mask)
    x, P, mu, loglik = motion.update(pred.x[leaf], pred.P[leaf], pred.mu[leaf], z[det])
    index = np.full(mask.shape, -1, dtype=np.int64)
    index[leaf, det] = np.arange(len(leaf))
    gain = scoring.hit_increment(loglik, cfg.association, p_d[leaf])
    if score_llr is not None and len(det):
        gain = gain + score_llr[det]
    w = cfg.association.class_llr_weight
    if w > 0 and det_lik is not None and len(det):
        gain = gain + w * scoring.class_llr(pred.cls[leaf], det_lik[det], cfg.classes.forgetting)
    return PairUpdates(leaf, det, x, P, mu, gain, index)


_TINY = float(np.finfo(float).tiny)


def survived(evidence: np.ndarray, p_survive: float) -> np.ndarray:
    """Existence log-odds after a step over which an existing object survives with probability
    `p_survive` (IPDA's prediction r -> p r): logit(p * sigmoid(e)), computed stably."""
    if p_survive >= 1.0:
        return evidence
    return math.log(p_survive) - np.logaddexp(math.log1p(-p_survive), -np.asarray(evidence))


def branch(
    pred: Leaves,
    parent: np.ndarray,
    det: np.ndarray,
    pairs: PairUpdates,
    det_lik: np.ndarray,
    det_gid: np.ndarray,
    miss: np.ndarray,
    stamp: float,
    cfg: TrackerConfig,
    blind: np.ndarray | None = None,
    amp: np.ndarray | None = None,
    det_score: np.ndarray | None = None,
    *,
    dt: float,
) -> Leaves:
    """Children of predicted leaves `parent`: a hit on detection det[i], or a miss where det[i] < 0.

    `blind` (per predicted leaf): the scan could not see it (outside its laser's field of view);
    such a leaf without a detection is not missed: its miss count, hit window and coasting
    flag stay as they were (its age still grows). `amp` (per detection): what its score adds
    to the reported evidence of the leaf that takes it (`lifecycle.score_evidence_*`);
    `det_score` (per detection): its score, kept as the child's `last_score`. `dt`: seconds
    since the tracker's previous step, over which the reported evidence decays
    (`lifecycle.score_evidence_survival_per_s` ** dt; 0, another laser's scan at the same
    stamp, keeps it)."""
    out = pred.take(parent)
    hit = det >= 0
    unseen = ~hit & (blind[parent] if blind is not None else False)
    was_missed = out.missed_now.copy()
    kept_bits = out.hit_bits.copy()
    p = pairs.index[parent[hit], det[hit]]
    out.x[hit], out.P[hit], out.mu[hit] = pairs.x[p], pairs.P[p], pairs.mu[p]
    gain = miss[parent].astype(float)
    gain[hit] = pairs.gain[p]
    out.score = out.score + gain
    shown = gain.copy()
    if amp is not None:
        shown[hit] += amp[det[hit]]
    lc = cfg.lifecycle
    keep = max(lc.score_evidence_survival_per_s ** max(dt, 0.0), _TINY)  # a long gap: ~0
    ev = survived(out.evidence, keep)
    out.evidence = np.minimum(ev + shown, lc.score_cap)
    out.max_score = np.maximum(out.max_score, out.score)
    out.hits = out.hits + hit
    out.misses = out.misses + (~hit & ~unseen)
    out.age = out.age + 1
    out.last_hit = np.where(hit, stamp, out.last_hit)
    if det_score is not None and hit.any():
        out.last_score[hit] = det_score[det[hit]]
    out.hit_bits = np.where(unseen, kept_bits, ((out.hit_bits << 1) | hit) & HIT_BITS_MASK)
    out.missed_now = np.where(unseen, was_missed, ~hit)
    if hit.any():
        out.cls[hit] = classes.update_posterior(out.cls[hit], det_lik[det[hit]], cfg.classes)
    used = np.full(len(parent), MISS, dtype=np.int64)
    used[hit] = det_gid[det[hit]]
    out.hist = np.concatenate([out.hist[:, 1:], used[:, None]], axis=1)
    return out


def births(
    z: np.ndarray,
    det_lik: np.ndarray,
    det_gid: np.ndarray,
    tids: np.ndarray,
    stamp: float,
    motion: MotionModel,
    cfg: TrackerConfig,
    amp: np.ndarray | None = None,
    det_score: np.ndarray | None = None,
) -> Leaves:
    """One new track per detection, with score ln(lambda_B / lambda_FA) (its evidence plus
    the detection's `amp`, see `branch`); `det_score`: the detections' scores (None: NaN)."""
    n = len(z)
    x, P, mu = motion.birth(z)
    s = np.full(n, scoring.birth_score(cfg.association))
    ev = s + (amp if amp is not None else 0.0)
    hist = np.full((n, cfg.association.n_scan), NOT_BORN, dtype=np.int64)
    hist[:, -1] = det_gid
    return Leaves(
        tid=tids.astype(np.int64), x=x, P=P, mu=mu, score=s, evidence=np.minimum(
            ev, cfg.lifecycle.score_cap), max_score=s.copy(),
        hits=np.ones(n, dtype=np.int64), misses=np.zeros(n, dtype=np.int64),
        age=np.ones(n, dtype=np.int64), last_hit=np.full(n, stamp),
        last_score=(np.full(n, np.nan) if det_score is None
                    else np.asarray(det_score, dtype=float).copy()),
        confirmed=np.zeros(n, dtype=bool), hit_bits=np.ones(n, dtype=np.int64),
        missed_now=np.zeros(n, dtype=bool), cls=classes.initial_posterior(det_lik),
        hist=hist,
    )
