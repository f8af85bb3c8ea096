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
from .association import assign
from .classes import likelihood_vector
from .clustering import find_clusters, prior_hypotheses
from .config import TrackerConfig
from .gating import gate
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
        self.hyps: Hyps = []
        self.stamp: float | None = None
        self.out_of_order = 0  # scans refused because their stamp went backwards
        self._next_id = 1
        self._next_gid = 0
        self._tracks: list[Track] = []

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
        self._tracks = self._report()
        return self._select(include_tentative)

    # ------------------------------------------------------------------ the steps
    def _measurements(self, detections: Sequence[Detection]):
        cfg = self.config
        dets = [d for d in detections if d.score >= cfg.association.min_detection_score]
        z = np.array([(d.x, d.y) for d in dets], dtype=float).reshape(-1, 2)
        if not np.isfinite(z).all():
            raise ValueError("detection positions must be finite")
        lik = np.array([likelihood_vector(d.probs, cfg.classes) for d in dets]).reshape(
            len(dets), len(cfg.classes.names)
        )
        gid = self._next_gid + np.arange(len(dets), dtype=np.int64)
        self._next_gid += len(dets)
        return z, lik, gid

    def _gate(self, pred: Leaves, z: np.ndarray, sensor) -> tuple[np.ndarray, np.ndarray]:
        """Chi-square gate on the moment-matched prediction, with the Euclidean cap; P_D per leaf."""
        xc, Pc = pred.combined()
        S, _, _ = self.motion.innovation(Pc)
        a = self.config.association
        mask, _ = gate(xc, S, z, a.gate_chi2, a.gate_euclid)
        sensor_xy = None if sensor is None else np.asarray(sensor, dtype=float)[:2]
        p_d = detection_probability(xc[:, :2], pred.tid, pred.confirmed, sensor_xy,
                                    a.detection_prob, a.occluded_detection_prob,
                                    a.occluder_half_width)
        return mask, p_d

    def _assign(self, pred, pairs, p_d, z, lik, gid, stamp) -> tuple[Leaves, Hyps]:
        """Cluster, form each cluster's k best joint assignments (Murty), build the children."""
        a = self.config.association
        m = len(z)
        gain = np.full((len(pred), m), -np.inf)
        gain[pairs.leaf, pairs.det] = pairs.gain
        leaf_cl, det_cl, ncl = find_clusters(pred.tid, pred.hist, pairs.leaf, pairs.det, m)
        priors = prior_hypotheses(self.hyps, leaf_cl, scoring.value(pred.score), a.max_hypotheses)
        miss, L0 = scoring.miss_increment(a, p_d), scoring.birth_score(a)
        ch = assign(priors, det_cl, ncl, gain, miss, pred.score, L0, a)
        kids = branch(pred, np.array(ch.parent, dtype=np.int64), np.array(ch.det, dtype=np.int64),
                      pairs, lik, gid, miss, stamp, self.config)
        bd = np.array(ch.birth_det, dtype=np.int64)
        tids = self._next_id + np.arange(len(bd))
        self._next_id += len(bd)
        born = births(z[bd], lik[bd], gid[bd], tids, stamp, self.motion, self.config)
        nk = len(kids)
        hyps = [
            [(s, np.array(kid + [nk + b for b in bb], dtype=np.int64)) for s, kid, bb in c]
            for c in ch.hyps
        ]
        return Leaves.concat([kids, born]), hyps

    def _lifecycle(self, leaves: Leaves, hyps: Hyps, stamp: float) -> tuple[Leaves, Hyps]:
        """Confirm, delete, and drop what no hypothesis uses any more."""
        lc = self.config.lifecycle
        lifecycle.confirm(leaves, lc)
        _, P = leaves.combined()
        hyps = drop_leaves(leaves, hyps, lifecycle.dead(leaves, P, stamp, lc))
        return collect(leaves, hyps)

    def _report(self) -> list[Track]:
        """The tracks of each cluster's best hypothesis."""
        rows = [c[0][1] for c in self.hyps if c and len(c[0][1])]
        if not rows:
            return []
        r = np.sort(np.concatenate(rows))
        sel = self.leaves.take(r)
        x, P = sel.combined()
        conf = scoring.confidence(sel.evidence)
        st = lifecycle.status(sel)
        names = self.config.classes.names
        tracks = []
        for i in np.argsort(sel.tid, kind="stable"):
            tracks.append(Track(
                id=int(sel.tid[i]), status=st[i], state=x[i].copy(), covariance=P[i].copy(),
                class_probs={n: float(p) for n, p in zip(names, sel.cls[i])},
                confidence=float(conf[i]), age=int(sel.age[i]), hits=int(sel.hits[i]),
                misses=int(sel.misses[i]),
            ))
        return tracks

    def _select(self, include_tentative: bool) -> list[Track]:
        if include_tentative:
            return list(self._tracks)
        return [t for t in self._tracks if t.status is not TrackStatus.TENTATIVE]
