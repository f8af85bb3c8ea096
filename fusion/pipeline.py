"""One perception pipeline: laser scans and odometry in, tracks in the odometry frame out.

`Pipeline` is plain Python (no ROS import): `odometry(stamp, pose)` feeds the robot's base pose,
`scan(topic, scan)` a laser scan; both return the `StepResult`s of the scans that could be
processed since (usually the one just given; none while the reorder window holds it; several
when a held scan is released). Each scan goes through the detector (with its own laser's
temporal history), its detections move laser -> base (the laser's mount) -> odom (the base
pose interpolated at the scan's stamp), and one tracker takes every laser's detections in stamp
order, with the laser's position for occlusion-aware P_D, its field of view (a track another
laser sees is not missed by this one) and its topic as the tracker's source. A detection that
stands on static structure (`fusion.static_structure`: its returns were there in that laser's
recent scans) reaches the tracker only near a published track: it starts no ghost track. Without odometry
(`odometry.source: scan_match`) one laser's own scans give the base poses
(`fusion.scan_odometry`).

Nothing is guessed: a scan whose laser has no mount, whose frame or beam geometry changed
(beam count, first angle, increment), with no odometry at
its stamp (late, stopped, a gap), older than what was already tracked, repeating its laser's
last stamp, or that the detector refuses (beam count, geometry) is dropped, counted in
`counters` under a named key and logged (the first few of each kind as warnings). An
odometry jump resets the tracker and the detector histories (a named warning): tracks in a
frame that jumped would be wrong. One odd scan cannot condemn the good ones after it: a
laser's frame and geometry are relearnt from `fusion.settled.RELEARN_AFTER` scans in a row
that agree (`frame_relearned`, `geometry_relearned`; the first scan may have been the faulty
one). A scan stamped far ahead of its laser's scans waits for that laser's next scan, which
says whether the data had a gap or the stamp was wrong (`fusion.stamp_ahead`: then it is
dropped, `stamp_ahead`), and `drow_track.clock.BACK_JUMP_AFTER` scans in a row older than the
tracker's time, their own stamps never going back, mean the clock went back (a restarted
clock): the pipeline resets and goes on from there (`clock_went_back`).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from drow_detect.detection import Detection as LaserDetection
from drow_detect.detector import Detector
from drow_detect.poses import Pose, check_pose, compose, transform_points
from drow_detect.scan import Scan
from drow_detect.temporal import ScanHistory
from drow_track.clock import BackJump
from drow_track.config import TrackerConfig
from drow_track.config import default_config_path as default_tracker_config
from drow_track.config import load_config as load_tracker_config
from drow_track.periods import StampPeriods
from drow_track.tracker import Tracker
from drow_track.types import Detection, FieldOfView, Track
from fusion.config import FusionConfig
from fusion.odometry_buffer import OdometryBuffer
from fusion.scan_odometry import ScanOdometry
from fusion.self_mask import SelfMask
from fusion.settled import RELEARN_AFTER, Settled
from fusion.stamp_ahead import StampAhead
from fusion.static_structure import StaticStructure

log = logging.getLogger(__name__)

STANDING_BEYOND_M = 0.3
STANDING_MAX_SHARE = 0.4
STANDING_MIN_RETURNS = 20
"""Stationary mode's check (`Pipeline._check_standing`): over this share of a scan's returns
lying more than this beyond its laser's first scan's means the robot moved."""
NOTED_COUNTERS = ("self_masked_returns", "static_withheld")
"""Counters of what the pipeline did to good input (returns masked as the robot's body,
detections on static structure kept from the tracker), not of refused input."""
LOGGED_PER_KIND = 3
"""Warnings logged per kind of dropped input; later ones go to the debug level (counted)."""
PERIOD_MARGIN = 0.25
"""A laser's next scan is taken as due no earlier than its last stamp plus (1 - this) periods:
a quarter period of stamp jitter (19 ms at 13 Hz, ten times the simulator's) before a scan
could come too late (dropped and counted `late`)."""


@dataclass(frozen=True)
class StepResult:
    """One processed scan: its detections (laser frame and odom), the tracks after it."""

    topic: str
    scan: Scan
    laser_pose: Pose  # the laser in odom at the scan's stamp
    detections: list[LaserDetection]  # laser frame, every detection with its score
    odom_detections: list[Detection]  # those the tracker took, in odom
    tracks: list[Track]
    withheld: tuple[Detection, ...] = ()  # odom: on static structure, kept from the tracker


class Pipeline:
    """Detector and tracker as one module (see the module doc)."""

    def __init__(self, config: FusionConfig | None = None, detector: Detector | None = None,
                 tracker: Tracker | None = None,
                 mounts: Mapping[str, Pose] | None = None, stationary: bool | None = None
                 ) -> None:
        """`mounts`: laser topic -> (x, y, yaw) in the base frame, for lasers the config gives
        none (drow-run reads them from the log's /tf_static); config mounts win. `stationary`
        (default: the config's odometry source is 'stationary'): odom = base throughout."""
        self.config = config or FusionConfig()
        self.detector = detector if detector is not None else Detector.load(
            self.config.model, precision=self.config.precision)
        if tracker is None:
            path = self.config.tracker_config or (
                default_tracker_config() if default_tracker_config().is_file() else None)
            tracker = Tracker(load_tracker_config(path) if path else TrackerConfig())
        missing = [c for c in tracker.config.classes.names
                   if c not in self.config.object_radius_m]
        if missing:
            raise ValueError(f"object_radius_m lacks the tracker's class(es) {missing}")
        self.tracker = tracker
        self.mounts: dict[str, Pose] = {t: check_pose(m, f"mount of {t}")
                                        for t, m in (mounts or {}).items()}
        for laser in self.config.lasers:
            if laser.mount is not None:
                self.mounts[laser.topic] = laser.mount
        self.self_mask = SelfMask.from_config(self.config)
        self.static = StaticStructure(self.config.static_structure)
        self.stationary = (self.config.odometry.source == "stationary" if stationary is None
                           else stationary)
        o = self.config.odometry  # keep what a held scan may still need
        self.odom = OdometryBuffer(o, keep_s=max(5.0, self.config.reorder_window_s + o.max_gap_s
                                                 + o.tolerance_s + 1.0))
        self.counters: Counter[str] = Counter()
        self._histories: dict[str, ScanHistory] = {}
        self._warmed: set[str] = set()  # lasers whose scans' batch shapes are warm
        self._back = BackJump()  # scans refused as older than the tracker's time, in a row
        self._ahead: StampAhead[tuple[Scan, list[LaserDetection] | None]] = StampAhead()
        self._frames: Settled[str] = Settled()  # per laser the frame its scans keep
        self._standing_ref: dict[str, Scan] = {}
        self._geometry: Settled[Scan] = Settled(Scan.same_geometry)  # ... and the beams
        self._adopting: dict[str, Scan] = {}  # per laser the scan whose frame and beams it adopts
        self._pending: list[tuple[float, int, str, Scan, list[LaserDetection] | None]] = []
        self._order = itertools.count()
        self._newest = -math.inf
        # per laser, its newest stamp so far (configured lasers not heard from yet: -inf) and its
        # recent stamp steps: a held scan goes on as soon as every other laser is past it or
        # cannot deliver an earlier scan any more (its next scan is due after it), else after
        # `reorder_window_s`; one laser alone never waits
        self._latest: dict[str, float] = {laser.topic: -math.inf for laser in self.config.lasers}
        self._periods = StampPeriods()  # each laser's period, measured from its stamps
        self._tracks: list[Track] = []
        sm = self.config.odometry.scan_match  # source scan_match: the laser whose scans move odom
        self._odometry_laser = (sm.topic or (self.config.lasers[0].topic if self.config.lasers
                                             else None)
                                if self.config.odometry.source == "scan_match" else None)
        self._scan_odometry: ScanOdometry | None = None
        self._refused: set[float] = set()  # stamps of its scans whose match was refused

    # -- inputs -----------------------------------------------------------------------------

    def set_mount(self, topic: str, mount: Pose) -> None:
        """Give (or change) a laser's mount in the base frame at run time: a ROS node reading
        /tf_static learns it after it starts. Until then that laser's scans are dropped
        (`no_mount`)."""
        self.mounts[topic] = check_pose(mount, f"mount of {topic}")

    def odometry(self, stamp: float, pose: Pose) -> list[StepResult]:
        """The robot base's pose in odom at `stamp`; returns the scans it lets through."""
        try:
            jumped, why = self.odom.add(float(stamp), pose, keep_from=(
                self._pending[0][0] if self._pending else math.inf))
        except ValueError as exc:  # NaN/inf in the pose: one bad message
            self.drop("odometry_refused", f"odometry at stamp {stamp}: {exc}; refused")
            return []
        if jumped:
            self.drop("odometry_jumps", f"odometry {why}: tracks and detector histories reset")
            self.reset()
        elif why is not None:
            self.drop("odometry_refused", f"odometry message refused: {why}")
            return []
        return self._release(final=False)

    def scan(self, topic: str, scan: Scan, detections: list[LaserDetection] | None = None
             ) -> list[StepResult]:
        """One laser scan; returns the scans processed now (in stamp order). `detections`:
        this scan's laser-frame detections when already known (an offline re-run with another
        tracker over the same detector output); the detector is not run then."""
        self.counters["scans"] += 1
        go, wrong = self._ahead.offer(topic, scan.stamp, (scan, detections))
        if wrong is not None:
            before = (f"{wrong.stamp - wrong.newest:.3f} s after this laser's scan before it "
                      f"({wrong.newest:.6f}) and " if math.isfinite(wrong.newest) else "")
            self.drop("stamp_ahead", f"{topic} scan at stamp {wrong.stamp:.6f}: {before}"
                                     f"{wrong.stamp - wrong.next_stamp:.3f} s after its next "
                                     f"({wrong.next_stamp:.6f}): a wrong stamp; dropped")
        out: list[StepResult] = []
        for held, known in go:
            out += self._enter(topic, held, known)
        return out

    def _enter(self, topic: str, scan: Scan, detections: list[LaserDetection] | None
               ) -> list[StepResult]:
        """A scan whose stamp follows its laser's (`fusion.stamp_ahead`) joins the reorder
        buffer (after its scan match, with `odometry.source: scan_match`)."""
        moved = self._scan_match(topic, scan)
        heapq.heappush(self._pending, (scan.stamp, next(self._order), topic, scan, detections))
        last = self._latest.get(topic, -math.inf)
        self._periods.add(topic, scan.stamp)
        self._latest[topic] = max(last, scan.stamp)
        self._newest = max(self._newest, scan.stamp)
        return moved + self._release(final=False)

    def flush(self) -> list[StepResult]:
        """Process every held scan (the end of a log), a scan held as stamped far ahead too:
        no later scan says it was wrong."""
        out: list[StepResult] = []
        for topic, (scan, known) in self._ahead.release():
            out += self._enter(topic, scan, known)
        return out + self._release(final=True)

    def reset(self) -> None:
        """Forget the tracks and every laser's temporal history (the odom frame jumped); track
        ids go on counting (`Tracker.restart`): a planner never sees one id on two objects."""
        self.tracker.restart()
        self._histories.clear()
        self.static.reset()
        self._tracks = []
        self.counters["resets"] += 1

    def _restart_time_line(self, stamp: float) -> None:
        """After the clock went back (`clock_went_back`): a reset, and everything kept by stamp
        begins again at `stamp`: odometry (the old line's poses are newer than any to come),
        the laser odometry, the lasers' periods and their latest stamps, the stationary check's
        first scans."""
        self.reset()
        self.odom = OdometryBuffer(self.config.odometry, keep_s=self.odom.keep_s)
        self._scan_odometry, self._refused = None, set()
        self._periods = StampPeriods()
        self._latest = {t: -math.inf for t in self._latest}
        self._newest = stamp
        self._ahead.restart()
        self._standing_ref.clear()

    @property
    def tracks(self) -> list[Track]:
        """The tracks after the last processed scan (confirmed and coasting)."""
        return list(self._tracks)

    # -- processing -------------------------------------------------------------------------

    def _release(self, final: bool, before: float = math.inf) -> list[StepResult]:
        """Process the held scans that may go now (`final`: all of them stamped before
        `before`), in stamp order."""
        out = []
        window = self.config.reorder_window_s
        while self._pending and self._pending[0][0] < before:
            stamp, _, held, _, _ = self._pending[0]
            refused = held == self._odometry_laser and stamp in self._refused
            if not (final or refused):  # a refused matched scan waits for nothing: it goes
                caught_up = all(self._no_earlier_scan(t, stamp) for t in self._latest
                                if t != held)
                if not caught_up and stamp > self._newest - window:
                    break  # another laser may still deliver an earlier scan
                if (not self.stationary and not self.odom.ready_for(stamp)
                        and stamp > self._newest - window - self.config.odometry.max_gap_s):
                    break  # its odometry may still come (waits at most max_gap_s of scans)
            _, _, topic, scan, known = heapq.heappop(self._pending)
            result = self._process(topic, scan, known)
            if result is not None:
                out.append(result)
        if self._refused:  # only held scans' refusals matter (others went another way)
            self._refused &= {st for st, _, tp, _, _ in self._pending
                              if tp == self._odometry_laser}
        return out

    def _scan_match(self, topic: str, scan: Scan) -> list[StepResult]:
        """With `odometry.source: scan_match`, the base pose from the odometry laser's scan
        (its own body masked first; `fusion.scan_odometry`), fed as odometry before the scan
        itself. A refused match is counted by its reason and its scan dropped when processed
        (other lasers' scans within `odometry.max_gap_s` interpolate across it, as across any
        short odometry gap); a restart first processes what was held (with the poses from
        before it), then forgets the tracks and the odometry."""
        if self.config.odometry.source != "scan_match":
            return []
        if self._odometry_laser is None:  # no laser configured: the log's only one (plan_log)
            self._odometry_laser = topic
        if topic != self._odometry_laser:
            return []
        mount = self.mounts.get(topic)
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        if mount is None:
            self.drop("scan_match_no_mount", f"{where}: the scan-matching laser has no mount, "
                                             f"so no laser has odometry; give its mount")
            return []
        if self._scan_odometry is None:
            self._scan_odometry = ScanOdometry(mount, self.config.odometry.scan_match)
        masked, _ = self.self_mask.apply(topic, scan, mount)
        step = self._scan_odometry.update(masked, mount)
        out: list[StepResult] = []
        if step.restarted:  # what was held from before it goes with the poses from before
            out = self._release(final=True, before=scan.stamp)
            self.drop("scan_match_restarts", f"{topic}: {step.why}; tracks reset")
            self.reset()
            self.odom.clear()
        elif step.pose is None:
            self.drop(step.kind, f"{topic} {step.why}; that scan is dropped")
            if step.kind != "scan_match_out_of_order":  # an old stamp: dropped as late anyway
                self._refused.add(scan.stamp)
            return []
        return out + self.odometry(scan.stamp, step.pose)

    def _no_earlier_scan(self, topic: str, stamp: float) -> bool:
        """Whether laser `topic` can no longer give a scan stamped before `stamp`: it already
        gave a later one, or its next one is due after it (its last stamp plus its period, the
        median of its recent steps (`drow_track.periods`), less PERIOD_MARGIN of it; a laser
        that skips scans only comes later). So steadily interleaved lasers never wait for each
        other."""
        last = self._latest[topic]
        if last >= stamp:
            return True
        period = self._periods.period(topic)
        return period is not None and last + (1.0 - PERIOD_MARGIN) * period > stamp

    def drop(self, kind: str, message: str) -> None:
        """Count one refused input (or one warning) under `kind` and log why (warnings for the
        first few of each kind)."""
        self.counters[kind] += 1
        level = logging.WARNING if self.counters[kind] <= LOGGED_PER_KIND else logging.DEBUG
        log.log(level, "%s (%s #%d)", message, kind, self.counters[kind])

    def adopt_laser(self, topic: str, scan: Scan) -> None:
        """Take `scan`'s frame and beam geometry as the laser's from that scan on, without the
        `RELEARN_AFTER` scans of its own: for a caller that checks its lasers' scans before the
        pipeline and has just relearnt them (`drow-node`), so that the two do not relearn one
        after the other. Call it before `scan(topic, scan)`; it takes effect when that scan is
        processed (its laser's older scans, still in the reorder buffer, keep the old rule).
        Counted by the caller, not here."""
        self._adopting[topic] = scan

    def _adopt(self, topic: str, scan: Scan) -> None:
        if self._adopting.get(topic) is not scan:
            return
        del self._adopting[topic]
        self._frames.adopt(topic, scan.frame_id)
        if self._geometry.adopt(topic, scan) is not None:
            self._forget_beams(topic)

    def _forget_beams(self, topic: str) -> None:
        """What a laser's old beam geometry left behind, dropped when it changes."""
        self._histories.pop(topic, None)  # a temporal model's past scans had the old beams
        self._standing_ref.pop(topic, None)  # the stationary check compares like with like
        self._warmed.discard(topic)  # the new beam count's batch shapes

    def _laser_pose(self, topic: str, scan: Scan) -> Pose | None:
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        fv = self._frames.check(topic, scan.frame_id)
        frame = fv.settled
        if not fv.ok:
            self.drop("frame_changed", f"{where}: frame '{scan.frame_id}', this laser's scans "
                                        f"are in '{frame}'; dropped")
            return None
        if fv.relearned is not None:
            self.drop("frame_relearned", f"{where}: this laser's last {RELEARN_AFTER} scans "
                                          f"were all in frame '{frame}', not '{fv.relearned}' "
                                          f"(its first scans'): taken as its frame from now")
        gv = self._geometry.check(topic, scan)
        first = gv.settled
        if not gv.ok:
            kind = "beam_count_changed" if first.n_beams != scan.n_beams else "geometry_changed"
            self.drop(kind, f"{where}: {scan.n_beams} beams from {scan.angle_min:.4f} rad by "
                            f"{scan.angle_increment:.6f}, this laser's scans have "
                            f"{first.n_beams} from {first.angle_min:.4f} by "
                            f"{first.angle_increment:.6f} (a reconfigured or faulty driver); "
                            f"dropped")
            return None
        if gv.relearned is not None:
            old = gv.relearned
            self._forget_beams(topic)
            self.drop("geometry_relearned", f"{where}: this laser's last {RELEARN_AFTER} scans "
                                             f"all had {scan.n_beams} beams from "
                                             f"{scan.angle_min:.4f} rad by "
                                             f"{scan.angle_increment:.6f}, not its first "
                                             f"scans' {old.n_beams} from {old.angle_min:.4f} by "
                                             f"{old.angle_increment:.6f}: taken as its geometry "
                                             f"from now")
        mount = self.mounts.get(topic)
        if mount is None:
            self.drop("no_mount", f"{where}: no mount for this laser (frame '{frame}'); give "
                                   f"it in the config or the log's /tf_static; dropped")
            return None
        if self.stationary:
            self._check_standing(topic, scan)
            return mount
        if topic == self._odometry_laser and scan.stamp in self._refused:
            self._refused.discard(scan.stamp)
            self.counters["scan_match_refused"] += 1  # its reason was logged when it came
            return None
        base, why = self.odom.pose_at(scan.stamp)
        if base is None:
            self.drop("no_odometry", f"{where}: {why}; dropped")
            return None
        return compose(base, mount)

    def _process(self, topic: str, scan: Scan, known: list[LaserDetection] | None = None
                 ) -> StepResult | None:
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        if self.tracker.stamp is not None and scan.stamp < self.tracker.stamp:
            if not self._back.refused(scan.stamp):
                self.drop("late", f"{where}: older than the tracker's time "
                                   f"{self.tracker.stamp:.6f} (past the reorder window); "
                                   f"dropped")
                return None
            self.drop("clock_went_back", f"{where}: {self._back.after} scans in a row were "
                                          f"older than the tracker's time "
                                          f"{self.tracker.stamp:.6f} (the clock went back, or "
                                          f"a laser's first scan was stamped far ahead): "
                                          f"tracking begins again here")
            self._restart_time_line(scan.stamp)
        else:
            self._back.clear()
        if self.tracker.source_stamps.get(topic) == scan.stamp:
            self.drop("repeated", f"{where}: repeats this laser's last stamp; dropped")
            return None
        self._adopt(topic, scan)
        pose = self._laser_pose(topic, scan)
        if pose is None:
            return None
        raw, scan = scan, self._self_masked(topic, scan)
        try:
            dets = self._detect(topic, scan, pose) if known is None else list(known)
        except ValueError as exc:
            self.drop("bad_scan", f"{where}: {exc}; dropped")
            return None
        place, mid = self._placer(topic, scan, pose)
        xy = place(np.array([(d.x, d.y) for d in dets], dtype=np.float64).reshape(-1, 2))
        kept = self._off_structure(topic, scan, mid, place, dets, xy)
        every = [Detection(float(p[0]), float(p[1]), d.score, dict(d.probs), d.cls)
                 for p, d in zip(xy, dets)]
        odom = [d for d, k in zip(every, kept) if k]
        fov = FieldOfView(pose[0], pose[1], pose[2], scan.angle_min, scan.angle_max,
                          scan.range_max, scan.range_min)
        tracks = self.tracker.step(scan.stamp, odom, False, (pose[0], pose[1]), source=topic,
                                   field_of_view=fov)
        self.counters["tracked"] += 1
        if self.config.static_structure.enabled:  # the masked body is seen through by none
            self.static.add(topic, scan, mid, place, blind=raw.valid & ~scan.valid)
        self._tracks = tracks
        return StepResult(topic, scan, pose, dets, odom, tracks,
                          tuple(d for d, k in zip(every, kept) if not k))

    def _off_structure(self, topic: str, scan: Scan, pose: Pose,
                       place: Callable[[np.ndarray], np.ndarray], dets: list[LaserDetection],
                       xy: np.ndarray) -> np.ndarray:
        """Which detections go to the tracker: all but those that stand on static structure
        (`fusion.static_structure`) away from every published track's predicted position
        (near one they may be its object; elsewhere they would only start ghost tracks).
        Only detections the tracker would take are judged. Counted: `static_withheld`."""
        kept = np.ones(len(dets), dtype=bool)
        cfg = self.config.static_structure
        if not (cfg.enabled and dets):
            return kept
        floor = self.tracker.config.association.min_detection_score
        rows = np.array([i for i, d in enumerate(dets) if d.score >= floor], dtype=np.int64)
        if len(rows):
            rows = rows[~self._near_published(xy[rows], scan.stamp, cfg.keep_near_track_m)]
        if not len(rows):
            return kept
        static = self.static.judge(topic, scan, pose,
                                   np.array([(dets[i].x, dets[i].y) for i in rows]), place).static
        kept[rows[static]] = False
        self.counters["static_withheld"] += int(static.sum())
        return kept

    def _near_published(self, xy: np.ndarray, stamp: float, radius: float) -> np.ndarray:
        """Per point (N, 2; odom): whether a published track's position, predicted to `stamp`
        at its velocity, lies within `radius`."""
        if not self._tracks or self.tracker.stamp is None:
            return np.zeros(len(xy), dtype=bool)
        state = np.array([t.state[:4] for t in self._tracks], dtype=float)
        at = state[:, :2] + state[:, 2:4] * max(0.0, stamp - self.tracker.stamp)
        d = np.linalg.norm(xy[:, None, :] - at[None, :, :], axis=2)
        return d.min(axis=1) <= radius

    def _check_standing(self, topic: str, scan: Scan) -> None:
        """Stationary mode assumes a standing robot; warn (counted as `moving_while_stationary`)
        where this laser's returns lie beyond its first scan's: people only ever come nearer
        than the background, a moving robot's walls move both ways (or where over 60 % of them
        moved at all). Measured: at most 22 % of the returns lie more than 0.3 m beyond (27 %
        moved) in the real standing recordings, 60-80 % in the 'empty room', whose robot moves.
        A check, not odometry: a robot driving straight down a corridor changes few ranges."""
        ref = self._standing_ref.setdefault(topic, scan)
        if not ref.same_geometry(scan):
            return
        both = ref.valid & scan.valid
        if both.sum() < STANDING_MIN_RETURNS:
            return
        change = scan.ranges[both] - ref.ranges[both]
        share = float(np.mean(change > STANDING_BEYOND_M))
        if share > STANDING_MAX_SHARE or np.mean(np.abs(change) > STANDING_BEYOND_M) > 0.6:
            self.drop("moving_while_stationary",
                      f"{topic} scan at stamp {scan.stamp:.6f}: {share:.0%} of its returns lie "
                      f"over {STANDING_BEYOND_M:g} m beyond this laser's first scan's: the robot "
                      f"moves, and stationary mode (odom = base) gives tracks in a moving frame; "
                      f"give the log's odometry")

    def _self_masked(self, topic: str, scan: Scan) -> Scan:
        """`scan` with the returns of the robot's own body read as no return (counted)."""
        scan, n = self.self_mask.apply(topic, scan, self.mounts.get(topic))
        if n:
            self.counters["self_masked_returns"] += n
        return scan

    def _placer(self, topic: str, scan: Scan, pose: Pose
                ) -> tuple[Callable[[np.ndarray], np.ndarray], Pose]:
        """How laser-frame points (N, 2) of `scan` go to odom, and the laser's pose in odom
        at mid-sweep. De-skewed (`deskew`, a moving robot, a scan with `time_increment`): each
        point with the laser pose at its own beam's time, the base pose interpolated between
        the scan's first and last beam; else every point with `pose`."""
        plain = (lambda xy: transform_points(pose, xy)), pose
        if not (self.config.deskew and not self.stationary and scan.time_increment != 0
                and scan.n_beams > 1):
            return plain
        if topic == self._odometry_laser:
            return plain  # its pose is the match of the whole sweep, as the match saw it
        sweep = (scan.n_beams - 1) * scan.time_increment
        first, _ = self.odom.pose_at(scan.stamp)
        last, why = self.odom.pose_at(scan.stamp + sweep)
        if first is None or last is None:
            self.drop("deskew_unavailable", f"{topic} scan at stamp {scan.stamp:.6f}: no "
                                             f"odometry over its sweep ({why}); not de-skewed")
            return plain
        mx, my, myaw = self.mounts[topic]
        turn = math.remainder(last[2] - first[2], 2 * math.pi)

        def laser_at(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            bx = first[0] + frac * (last[0] - first[0])  # the base at that beam's time
            by = first[1] + frac * (last[1] - first[1])
            bphi = first[2] + frac * turn
            c, s = np.cos(bphi), np.sin(bphi)
            return bx + c * mx - s * my, by + s * mx + c * my, bphi + myaw

        def place(xy: np.ndarray) -> np.ndarray:
            xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
            frac = np.clip(scan.beam_index(np.arctan2(xy[:, 1], xy[:, 0])) / (scan.n_beams - 1),
                           0.0, 1.0)
            lx, ly, lphi = laser_at(frac)  # base <- laser <- point, per point
            cl, sl = np.cos(lphi), np.sin(lphi)
            return np.stack([lx + cl * xy[:, 0] - sl * xy[:, 1],
                             ly + sl * xy[:, 0] + cl * xy[:, 1]], axis=1)

        mid = laser_at(np.array(0.5))
        return place, (float(mid[0]), float(mid[1]), float(mid[2]))

    def _detect(self, topic: str, scan: Scan, pose: Pose) -> list[LaserDetection]:
        det = self.detector
        if topic not in self._warmed:  # a laser's first scan: every batch shape it can give
            t0 = time.perf_counter()
            n = det.warm_up(scan.n_beams)
            self._warmed.add(topic)
            log.info("%s: the detector warmed %d batch shapes for %d beams in %.2f s", topic, n,
                     scan.n_beams, time.perf_counter() - t0)
        if not det.temporal:
            return det.detect(scan)
        history = self._histories.setdefault(topic, det.history())
        channels = history.step(scan, pose, det.config.cutout.padding_depth)
        return det.detect_batch([scan], [np.asarray(channels)])[0]
