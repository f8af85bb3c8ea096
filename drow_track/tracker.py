"""The multi-hypothesis Kalman tracker: one `step` per scan.

`Tracker.step` reads as the algorithm: predict -> gate -> hypothesise -> assign (Murty) ->
prune -> update lifecycle -> report. With k_best = 1 the same code is global nearest neighbour.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from . import lifecycle, scoring
from .association import assign, assign_solo
from .classes import likelihood_matrix
from .clustering import find_clusters, prior_hypotheses
from .config import TrackerConfig
from .gating import gate, gate_any_model
from .hypotheses import Leaves, births, branch, hypothesise, predict_leaves
from .motion import MotionModel
from .occlusion import detection_probability
from .pruning import Hyps, collect, drop_leaves, n_scan_prune
from .types import Detection, Track, TrackStatus

log = logging.getLogger(__name__)


class Tracker:
    """Track-oriented MHT over per-scan detections in the fixed (odom) frame."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config if config is not None else TrackerConfig()
        self.motion = MotionModel(self.config.motion)
        c = self.config
        self.leaves = Leaves.empty(self.motion.n_models, len(c.classes.names), c.association.n_scan)
        self.hyps = Hyps.empty()
        self.stamp: float | None = None
        self.out_of_order = 0  # scans refused because their stamp went backwards
        self._next_tid = 1  # internal track (tree) ids, one per hypothesised track, clutter included
        self._next_id = 1  # public ids, given at confirmation
        self._public: dict[int, int] = {}  # internal tid -> public id
        self._next_gid = 0
        self._shown: Leaves | None = None  # the reported leaves, made into Tracks on demand
        self._tracks: dict[bool, list[Track]] = {True: [], False: []}

    # ------------------------------------------------------------------ the loop
    def step(
        self,
        stamp: float,
        detections: Sequence[Detection],
        include_tentative: bool = False,
        sensor: Sequence[float] | None = None,
    ) -> list[Track]:
        """Advance to `stamp` with one scan's detections; return the current tracks.

        `sensor`, the laser's (x, y) in the fixed frame, enables occlusion-aware P_D (tracks
        behind nearer confirmed tracks are expected to be missed). A stamp earlier than the last one is refused (warning, counted in `out_of_order`) and
        the previous tracks are returned; an empty scan is a normal step (every track misses).
        """
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        if self.stamp is not None and stamp < self.stamp:
            self.out_of_order += 1
            log.warning("refused out-of-order scan at %.6f (< %.6f); %d refused so far",
                        stamp, self.stamp, self.out_of_order)
            return self._select(include_tentative)
        dt = 0.0 if self.stamp is None else stamp - self.stamp
        z, lik, gid = self._measurements(detections)
        cfg = self.config

        pred = predict_leaves(self.leaves, self.motion, dt)
        mask, p_d = self._gate(pred, z, sensor)
        pairs = hypothesise(pred, z, mask, p_d, self.motion, cfg)
        children, hyps = self._assign(pred, pairs, p_d, z, lik, gid, stamp)
        hyps = n_scan_prune(children, hyps)
        leaves, hyps = self._lifecycle(children, hyps, stamp)

        self.leaves, self.hyps, self.stamp = leaves, hyps, stamp
        self._report()
        return self._select(include_tentative)

    # ------------------------------------------------------------------ the steps
    def _measurements(self, detections: Sequence[Detection]):
        cfg = self.config
        dets = [d for d in detections if d.score >= cfg.association.min_detection_score]
        z = np.array([(d.x, d.y) for d in dets], dtype=float).reshape(-1, 2)
        if not np.isfinite(z).all():
            raise ValueError("detection positions must be finite")
        lik = likelihood_matrix([d.probs for d in dets], cfg.classes)
        gid = self._next_gid + np.arange(len(dets), dtype=np.int64)
        self._next_gid += len(dets)
        return z, lik, gid

    def _gate(self, pred: Leaves, z: np.ndarray, sensor) -> tuple[np.ndarray, np.ndarray]:
        """Chi-square gate with the Euclidean cap; P_D per leaf.

        Young tracks gate on the moment-matched prediction. A mature track (`mature_hits`)
        also accepts what any one of its motion models predicts: when a person who stood still
        walks off, the constant-velocity model sees the first steps while the moment-matched
        gate, pulled towards the stationary model, does not, and the track would be lost to a
        new one. (For young tracks, mostly clutter, the wider gate only feeds ghosts.)
        """
        xc, Pc = pred.combined()
        S, _, _ = self.motion.innovation(Pc)
        a = self.config.association
        mask, _ = gate(xc, S, z, a.gate_chi2, a.gate_euclid)
        mature = pred.hits >= self.config.lifecycle.mature_hits
        if pred.x.shape[1] > 1 and mature.any() and len(z):
            m = np.nonzero(mature)[0]
            Sm, _, _ = self.motion.innovation(pred.P[m])
            mask[m] |= gate_any_model(pred.x[m], Sm, z, a.gate_chi2, a.gate_euclid)
        sensor_xy = None if sensor is None else np.asarray(sensor, dtype=float)[:2]
        p_d = detection_probability(xc[:, :2], pred.tid, pred.confirmed, sensor_xy,
                                    a.detection_prob, a.occluded_detection_prob,
                                    a.occluder_half_width)
        return mask, p_d

    def _assign(self, pred, pairs, p_d, z, lik, gid, stamp) -> tuple[Leaves, Hyps]:
        """Cluster, form each cluster's k best joint assignments (Murty), build the children.

        The common clusters take array paths: a lone detection starts a track, and a cluster of
        one track with at most one detection (`assign_solo`); the rest go through Murty.
        """
        a = self.config.association
        m = len(z)
        gain = np.full((len(pred), m), -np.inf)
        gain[pairs.leaf, pairs.det] = pairs.gain
        leaf_cl, det_cl, ncl = find_clusters(pred.tid, pred.hist, pairs.leaf, pairs.det, m)
        v = scoring.value(pred.score)
        solo, priors = prior_hypotheses(self.hyps, leaf_cl, ncl, v, a.max_hypotheses)
        n_det = np.bincount(det_cl, minlength=ncl)
        det_of = np.full(ncl, -1, dtype=np.int64)
        det_of[det_cl] = np.arange(m)
        simple = n_det[leaf_cl[solo]] <= 1
        for r in solo[~simple].tolist():
            priors[int(leaf_cl[r])] = [(float(v[r]), np.array([r], dtype=np.int64))]
        has_leaf = np.zeros(ncl, dtype=bool)
        has_leaf[leaf_cl] = True
        lone = np.nonzero(~has_leaf[det_cl])[0]  # detections no track gates: each starts a track

        miss, L0 = scoring.miss_increment(a, p_d), scoring.birth_score(a)
        ch = assign(priors, det_cl, ncl, gain, miss, pred.score, L0, a)
        fast = assign_solo(solo[simple], det_of[leaf_cl[solo[simple]]], gain, miss, pred.score, L0, a)

        nk0, nb0 = len(ch.parent), len(ch.birth_det)
        parent = np.concatenate([np.array(ch.parent, dtype=np.int64), fast.parent])
        det = np.concatenate([np.array(ch.det, dtype=np.int64), fast.det])
        kids = branch(pred, parent, det, pairs, lik, gid, miss, stamp, self.config)
        bd = np.concatenate([np.array(ch.birth_det, dtype=np.int64), fast.birth_det, lone])
        tids = self._next_tid + np.arange(len(bd))
        self._next_tid += len(bd)
        born = births(z[bd], lik[bd], gid[bd], tids, stamp, self.motion, self.config)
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

    def _lifecycle(self, leaves: Leaves, hyps: Hyps, stamp: float) -> tuple[Leaves, Hyps]:
        """Confirm, delete, and drop what no hypothesis uses any more."""
        lc = self.config.lifecycle
        lifecycle.confirm(leaves, lc)
        _, P = leaves.combined()
        hyps = drop_leaves(leaves, hyps, lifecycle.dead(leaves, P, stamp, lc))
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
        conf = scoring.confidence(sel.evidence).tolist()
        age, hits, misses = sel.age.tolist(), sel.hits.tolist(), sel.misses.tolist()
        confirmed = sel.confirmed.tolist()
        public = self._public
        tracks = []
        for i, t in enumerate(sel.tid.tolist()):
            tracks.append(Track(
                id=public[t] if confirmed[i] else -t, status=st[i], state=x[i],
                covariance=P[i], class_probs=dict(zip(names, cls[i])),
                confidence=conf[i], age=age[i], hits=hits[i], misses=misses[i],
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
