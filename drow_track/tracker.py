"""The multi-hypothesis Kalman tracker: one `step` per scan.

`Tracker.step` reads as the algorithm: predict -> gate -> hypothesise -> assign (Murty) ->
prune -> update lifecycle -> report. With k_best = 1 the same code is global nearest neighbour.
The work per scan is bounded: each hypothesis gates at most its `max_gate_detections` nearest
detections, and clusters over the size caps (or past the scan's Murty budget) take one best
assignment instead of Murty's k best, counted in `Tracker.degraded_clusters` for diagnostics.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from . import lifecycle, scoring
from .association import assign, assign_solo
from .classes import detection_probs, likelihood_matrix
from .clustering import find_clusters, prior_hypotheses
from .config import TrackerConfig
from .periods import StampPeriods
from .gating import gate_any_model, gate_mask
from .hypotheses import Leaves, births, branch, hypothesise, predict_leaves
from .motion import MotionModel
from .clock import BackJump
from .occlusion import detection_probability
from .pruning import Hyps, collect, drop_leaves, n_scan_prune
from .types import Detection, FieldOfView, Track

log = logging.getLogger(__name__)


def _nearest_only(mask: np.ndarray, xy: np.ndarray, z: np.ndarray, cap: int) -> np.ndarray:
    """Keep, in each row of the gate mask (h, m), only the `cap` gated detections nearest xy[h].

    Bounds the pairs (Kalman updates, cost entries) in dense clutter; a detection that loses
    every gate this way is not dropped: it starts a track like any other ungated detection.
    """
    if mask.shape[1] <= cap:
        return mask
    leaf, det = np.nonzero(mask)
    count = np.bincount(leaf, minlength=len(mask))
    if len(leaf) == 0 or count.max() <= cap:
        return mask
    d = ((z[det] - xy[leaf]) ** 2).sum(-1)
    order = np.lexsort((d, leaf))  # by row, nearest first
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order)) - (np.cumsum(count) - count)[leaf[order]]
    far = rank >= cap
    mask[leaf[far], det[far]] = False
    return mask


class Tracker:
    """Track-oriented MHT over per-scan detections in the fixed (odom) frame."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config if config is not None else TrackerConfig()
        self.motion = MotionModel(self.config.motion)
        self.restart()  # no tracks, no time
        self.out_of_order = 0  # scans refused: stamp before `stamp`, or repeated by its source
        self.clock_resets = 0  # times the clock went back (`drow_track.clock`) and tracking began again
        self._back = BackJump()
        self.degraded_clusters = 0  # cluster solves that took one best assignment (size caps)
        self._next_tid = 1  # internal track (tree) ids, one per hypothesised track, clutter included
        self._next_id = 1  # public ids, given at confirmation
        self._next_gid = 0

    # ------------------------------------------------------------------ the loop
    def step(
        self,
        stamp: float,
        detections: Sequence[Detection],
        include_tentative: bool = False,
        sensor: Sequence[float] | None = None,
        *,
        source: str | None = None,
        field_of_view: FieldOfView | None = None,
    ) -> list[Track]:
        """Advance to `stamp` with one scan's detections; return the current tracks.

        `sensor`, the laser's (x, y) in the fixed frame, enables occlusion-aware P_D (tracks
        behind nearer confirmed tracks are expected to be missed). `field_of_view`: where this
        scan could see anything; a track outside it has P_D = 0 and is not counted as missed
        (another laser's scan says nothing about it). `source` names the sensor
        (e.g. the laser's frame_id; None is one anonymous sensor). Time never goes back: a
        stamp earlier than the tracker's time (`stamp`, the latest stamp of any source), or
        equal to the last stamp of the same source (a repeated scan, no new evidence), is
        refused (warning, counted in `out_of_order`) and the previous tracks are returned. An
        equal stamp from another source is a second update at dt = 0. An empty scan is a normal
        step (every track misses). Tracks unseen for longer than their coast time are deleted
        before the prediction, whatever the gap. Raises ValueError for a non-finite stamp or
        detection position.
        """
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        if self._refuse(stamp, source):
            return self._select(include_tentative)
        dt = 0.0 if self.stamp is None else stamp - self.stamp
        if self.stamp is None or dt > self.config.lifecycle.warmup_gap_s:
            self._warm_from = stamp
        z, lik, gid, amp, llr, scores = self._measurements(detections)
        cfg = self.config
        self._age_out(stamp, dt)

        pred = predict_leaves(self.leaves, self.motion, dt)
        mask, p_d, blind = self._gate(pred, z, sensor, field_of_view)
        pairs = hypothesise(pred, z, mask, p_d, self.motion, cfg, llr, lik)
        children, hyps = self._assign(pred, pairs, p_d, z, lik, gid, stamp, blind, amp, scores,
                                      dt)
        hyps = n_scan_prune(children, hyps)
        leaves, hyps = self._lifecycle(children, hyps, stamp)

        self.leaves, self.hyps, self.stamp = leaves, hyps, stamp
        self._periods.add(source, stamp)
        self.source_stamps[source] = stamp
        self._report()
        return self._select(include_tentative)

    def scan_period(self) -> float:
        """The slowest source's measured scan period (s; `drow_track.periods`), else
        `lifecycle.scan_period_s`. A track counts as seen now (h of `ConfidenceConfig`) for
        0.75 of it after a detection, so the other lasers' scans in between do not unsee it,
        whatever their rate."""
        return self._periods.slowest(self.config.lifecycle.scan_period_s)

    def gap_period(self) -> float:
        """The fastest source's measured scan period (s), else `lifecycle.scan_period_s`: a
        step longer than 1.5 of it lost scans (counted in the tracks' `misses` and `age`), so
        a 7.5-Hz laser's steady 133 ms are no gap whatever the configured period."""
        return self._periods.fastest(self.config.lifecycle.scan_period_s)

    # ------------------------------------------------------------------ the steps
    def _refuse(self, stamp: float, source: str | None) -> bool:
        """Whether a scan is refused: its stamp goes back, or its source repeats its last stamp."""
        if self.stamp is None:
            return False
        if stamp < self.stamp:
            if self._back.refused(stamp):
                log.warning("the clock went back: %d scans in a row since one at %.6f were "
                            "older than the tracker's time %.6f; tracking begins again at "
                            "%.6f (the tracks are dropped)", self._back.after, stamp,
                            self.stamp, stamp)
                self.restart()
                self.clock_resets += 1
                return False
            why = f"< {self.stamp:.6f}"
        elif self.source_stamps.get(source) == stamp:
            why = f"repeats the last stamp of source {source!r}"
        else:
            self._back.clear()
            return False
        self.out_of_order += 1
        log.warning("refused out-of-order scan at %.6f (%s); %d refused so far",
                    stamp, why, self.out_of_order)
        return True

    def restart(self) -> None:
        """Begin again: no tracks, no time (the clock went back, or the caller's odom frame
        jumped); public ids go on counting, so an id is never given to two objects in one
        run, and the counters go on too."""
        c = self.config
        self.leaves = Leaves.empty(self.motion.n_models, len(c.classes.names), c.association.n_scan)
        self.hyps = Hyps.empty()
        self.stamp: float | None = None  # the tracker's time: the latest stamp processed
        self.source_stamps: dict[str | None, float] = {}  # the last stamp processed per source
        self._periods = StampPeriods()  # each source's scan period, measured from its stamps
        self._public: dict[int, int] = {}  # internal tid -> public id
        self._shown: Leaves | None = None  # the reported leaves, made into Tracks on demand
        self._warm_from: float | None = None  # the stamp the latest start-up began at
        self._tracks: dict[bool, list[Track]] = {True: [], False: []}

    def _age_out(self, stamp: float, dt: float) -> None:
        """Before predicting: delete leaves unseen too long at `stamp`, book the gap's lost scans."""
        lc = self.config.lifecycle
        gone = lifecycle.stale(self.leaves, stamp, lc, self.scan_period())
        if gone.any():
            self.leaves, self.hyps = collect(self.leaves, drop_leaves(self.leaves, self.hyps, gone))
        lifecycle.count_gap(self.leaves, lifecycle.gap_scans(dt, self.gap_period()))

    def _measurements(self, detections: Sequence[Detection]):
        cfg = self.config
        dets = [d for d in detections if d.score >= cfg.association.min_detection_score]
        z = np.array([(d.x, d.y) for d in dets], dtype=float).reshape(-1, 2)
        if not np.isfinite(z).all():
            raise ValueError("detection positions must be finite")
        lik = likelihood_matrix([detection_probs(d, i, cfg.classes.names)
                                 for i, d in enumerate(dets)], cfg.classes)
        gid = self._next_gid + np.arange(len(dets), dtype=np.int64)
        self._next_gid += len(dets)
        lc = cfg.lifecycle
        scores = np.array([d.score for d in dets], dtype=float)
        s = np.clip(scores, 1e-6, 1 - 1e-6)
        prior = math.log(lc.score_evidence_prior / (1 - lc.score_evidence_prior))
        log_odds = np.clip(np.log(s / (1 - s)) - prior, -lc.score_evidence_clip,
                           lc.score_evidence_clip)
        return (z, lik, gid, lc.score_evidence_weight * log_odds,
                cfg.association.score_llr_weight * log_odds, scores)

    def _gate(self, pred: Leaves, z: np.ndarray, sensor, field_of_view: FieldOfView | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Chi-square gate with the Euclidean cap; P_D per leaf; which leaves the scan's
        laser cannot see (outside `field_of_view`: P_D 0, and they gate no detection).

        Young tracks gate on the moment-matched prediction. A mature track (`mature_hits`)
        also accepts what any one of its motion models predicts: when a person who stood still
        walks off, the constant-velocity model sees the first steps while the moment-matched
        gate, pulled towards the stationary model, does not, and the track would be lost to a
        new one. (For young tracks, mostly clutter, the wider gate only feeds ghosts.)
        """
        xc, Pc = pred.combined()
        S, _, _ = self.motion.innovation(Pc)
        a = self.config.association
        mask = gate_mask(xc, S, z, a.gate_chi2, a.gate_euclid)
        mature = pred.hits >= self.config.lifecycle.mature_hits
        if pred.x.shape[1] > 1 and mature.any() and len(z):
            m = np.nonzero(mature)[0]
            Sm, _, _ = self.motion.innovation(pred.P[m])
            mask[m] |= gate_any_model(pred.x[m], Sm, z, a.gate_chi2, a.gate_euclid)
        mask = _nearest_only(mask, xc[:, :2], z, a.max_gate_detections)
        sensor_xy = None if sensor is None else np.asarray(sensor, dtype=float)[:2]
        p_d = detection_probability(xc[:, :2], pred.tid, pred.confirmed, sensor_xy,
                                    a.detection_prob, a.occluded_detection_prob,
                                    a.occluder_half_width)
        blind = np.zeros(len(p_d), dtype=bool)
        if field_of_view is not None and len(p_d):
            blind = ~field_of_view.contains(xc[:, :2])
            p_d[blind] = 0.0
            mask[blind] = False
        return mask, p_d, blind

    def _assign(self, pred, pairs, p_d, z, lik, gid, stamp, blind, amp, scores, dt
                ) -> tuple[Leaves, Hyps]:
        """Cluster, form each cluster's k best joint assignments (Murty), build the children.
        A child or new track whose detection is sure (scored at least
        `lifecycle.confirm_detection_score`) is confirmed at once when no confirmed track gates
        that detection (near one, the detection may be that track's object: confirming an
        alternative at once would give the object a second id).

        The common clusters take array paths: a lone detection starts a track, and a cluster of
        one track with at most one detection (`assign_solo`); the rest go through Murty, except
        clusters over a size cap, which take one best assignment (counted in `degraded_clusters`).
        """
        a = self.config.association
        m = len(z)
        gain = np.full((len(pred), m), -np.inf)
        gain[pairs.leaf, pairs.det] = pairs.gain
        leaf_cl, det_cl, ncl = find_clusters(pred.tid, pred.hist, pairs.leaf, pairs.det, m)
        v = scoring.value(pred.score)
        n_det = np.bincount(det_cl, minlength=ncl)
        degraded = self._oversized(pred.tid, leaf_cl, n_det)
        solo, priors = prior_hypotheses(self.hyps, leaf_cl, ncl, v, a.max_hypotheses, degraded)
        det_of = np.full(ncl, -1, dtype=np.int64)
        det_of[det_cl] = np.arange(m)
        simple = n_det[leaf_cl[solo]] <= 1
        for r in solo[~simple].tolist():
            priors[int(leaf_cl[r])] = [(float(v[r]), np.array([r], dtype=np.int64))]
        has_leaf = np.zeros(ncl, dtype=bool)
        has_leaf[leaf_cl] = True
        lone = np.nonzero(~has_leaf[det_cl])[0]  # detections no track gates: each starts a track

        if priors:
            self.degraded_clusters += int(degraded[np.fromiter(priors, dtype=np.int64)].sum())
        miss, L0 = scoring.miss_increment(a, p_d), scoring.birth_score(a)
        ch = assign(priors, det_cl, ncl, gain, miss, pred.score, L0, a, degraded)
        fast = assign_solo(solo[simple], det_of[leaf_cl[solo[simple]]], gain, miss, pred.score, L0, a)

        nk0, nb0 = len(ch.parent), len(ch.birth_det)
        parent = np.concatenate([np.array(ch.parent, dtype=np.int64), fast.parent])
        det = np.concatenate([np.array(ch.det, dtype=np.int64), fast.det])
        kids = branch(pred, parent, det, pairs, lik, gid, miss, stamp, self.config, blind, amp,
                      scores, dt=dt)
        bd = np.concatenate([np.array(ch.birth_det, dtype=np.int64), fast.birth_det, lone])
        tids = self._next_tid + np.arange(len(bd))
        self._next_tid += len(bd)
        born = births(z[bd], lik[bd], gid[bd], tids, stamp, self.motion, self.config, amp[bd],
                      scores[bd])
        sure_at = self._sure_score(stamp)
        free = scores >= sure_at if sure_at is not None else None
        if free is not None and free.any():  # sure, away from every confirmed track: confirmed
            free[pairs.det[pred.confirmed[pairs.leaf]]] = False
            hit = det >= 0
            kids.confirmed[hit] |= free[det[hit]]
            born.confirmed |= free[bd]
        nk = len(kids)
        multi = [
            [(s, np.array(kid + [nk + b for b in bb], dtype=np.int64)) for s, kid, bb in c]
            for c in ch.hyps
        ] + [
            [(s, np.array([nk0 + k for k in kid] + [nk + nb0 + b for b in bb], dtype=np.int64))
             for s, kid, bb in c]
            for c in fast.hyps
        ]
        first_lone = nk + nb0 + len(fast.birth_det)
        solo_rows = np.concatenate([nk0 + fast.solo, first_lone + np.arange(len(lone))])
        return Leaves.concat([kids, born]), Hyps(solo_rows.astype(np.int64), multi)

    def _sure_score(self, stamp: float) -> float | None:
        """The detector score that confirms at once now: `confirm_detection_score`, or within
        `warmup_s` of the latest start-up `warmup_confirm_score` if lower (None: none does)."""
        lc = self.config.lifecycle
        sure = lc.confirm_detection_score
        if lc.warmup_s is not None and self._warm_from is not None and \
                stamp - self._warm_from <= lc.warmup_s:
            sure = lc.warmup_confirm_score if sure is None else min(sure, lc.warmup_confirm_score)
        return sure

    def _oversized(self, tid: np.ndarray, leaf_cl: np.ndarray, n_det: np.ndarray) -> np.ndarray:
        """Clusters to solve by one best assignment: too big for Murty, or beyond the step's budget.

        A cluster is too big with more tracks (trees) or detections than the caps. Of the rest,
        those of two or more tracks share `max_murty_tracks` per step, smallest clusters first;
        the ones that do not fit are degraded too, so a scan's Murty work stays bounded.
        """
        a = self.config.association
        _, first = np.unique(tid, return_index=True)
        n_trk = np.bincount(leaf_cl[first], minlength=len(n_det))
        out = (n_trk > a.max_cluster_tracks) | (n_det > a.max_cluster_detections)
        multi = np.nonzero(~out & (n_trk > 1))[0]
        if n_trk[multi].sum() > a.max_murty_tracks:
            by_size = multi[np.argsort(n_trk[multi], kind="stable")]
            out[by_size[np.cumsum(n_trk[by_size]) > a.max_murty_tracks]] = True
        return out

    def _lifecycle(self, leaves: Leaves, hyps: Hyps, stamp: float) -> tuple[Leaves, Hyps]:
        """Confirm, delete, and drop what no hypothesis uses any more."""
        lc = self.config.lifecycle
        lifecycle.confirm(leaves, lc)
        _, P = leaves.combined()
        hyps = drop_leaves(leaves, hyps, lifecycle.dead(leaves, P, stamp, lc, self.scan_period()))
        return collect(leaves, hyps)

    def _report(self) -> None:
        """Select the tracks of each cluster's best hypothesis; confirmed ones get public ids.

        Public ids count 1, 2, 3, ... in the order tracks are first reported confirmed (by
        internal id within a scan); ids of tracks that are gone are forgotten.
        """
        r = self.hyps.best_rows()  # one leaf per tree: the track ids are unique
        sel = self.leaves.take(r[np.argsort(self.leaves.tid[r])])
        public = self._public
        for t in sel.tid[sel.confirmed].tolist():
            if t not in public:
                public[t] = self._next_id
                self._next_id += 1
        if len(public) > 2 * len(sel) + 16:  # forget tracks no longer hypothesised
            alive = set(self.leaves.tid.tolist())
            self._public = {t: p for t, p in public.items() if t in alive}
        self._shown = sel
        self._tracks = {}

    def _make_tracks(self, sel: Leaves) -> list[Track]:
        x, P = sel.combined()
        x, P = np.array(x), np.array(P)  # one copy each: the tracks hold rows of these
        st = lifecycle.status(sel)
        names = self.config.classes.names
        cls = sel.cls.tolist()
        seen = scoring.seen_now(self.stamp, sel.last_hit, self.scan_period())
        conf = scoring.calibrated_confidence(sel.evidence, seen, sel.last_score,
                                             self.config).tolist()
        age, hits, misses = sel.age.tolist(), sel.hits.tolist(), sel.misses.tolist()
        last_seen, last_score = sel.last_hit.tolist(), sel.last_score.tolist()
        confirmed = sel.confirmed.tolist()
        public = self._public
        tracks = []
        for i, t in enumerate(sel.tid.tolist()):
            tracks.append(Track(
                id=public[t] if confirmed[i] else -t, status=st[i], state=x[i],
                covariance=P[i], class_probs=dict(zip(names, cls[i])),
                confidence=conf[i], age=age[i], hits=hits[i], misses=misses[i],
                last_seen=last_seen[i], last_score=last_score[i],
            ))
        return tracks

    def _select(self, include_tentative: bool) -> list[Track]:
        """The reported tracks (built once per scan and kind), in order of birth."""
        got = self._tracks.get(include_tentative)
        if got is None:
            sel = self._shown
            if not include_tentative:
                sel = sel.take(np.nonzero(sel.confirmed)[0])
            got = self._tracks[include_tentative] = self._make_tracks(sel) if len(sel) else []
        return list(got)
