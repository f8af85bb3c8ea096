"""One perception pipeline: laser scans and odometry in, tracks in the odometry frame out.

`Pipeline` is plain Python (no ROS import): `odometry(stamp, pose)` feeds the robot's base pose,
`scan(topic, scan)` a laser scan; both return the `StepResult`s of the scans that could be
processed since (usually the one just given; none while the reorder window holds it; several
when a held scan is released). Each scan goes through the detector (with its own laser's
temporal history), its detections move laser -> base (the laser's mount) -> odom (the base
pose interpolated at the scan's stamp), and one tracker takes every laser's detections in stamp
order, with the laser's position for occlusion-aware P_D, its field of view (a track another
laser sees is not missed by this one) and its topic as the tracker's source.

Nothing is guessed: a scan whose laser has no mount, whose frame changed, with no odometry at
its stamp (late, stopped, a gap), older than what was already tracked, repeating its laser's
last stamp, or that the detector refuses (beam count, geometry) is dropped, counted in
`counters` under a named key and logged (the first few of each kind as warnings). An
odometry jump resets the tracker and the detector histories (a named warning): tracks in a
frame that jumped would be wrong.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from drow_detect.detector import Detection as LaserDetection
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from drow_detect.temporal import Pose, ScanHistory, check_pose, compose
from drow_track.config import TrackerConfig
from drow_track.config import default_config_path as default_tracker_config
from drow_track.config import load_config as load_tracker_config
from drow_track.tracker import Tracker
from drow_track.types import Detection, FieldOfView, Track
from fusion.config import FusionConfig
from fusion.odometry_buffer import OdometryBuffer

log = logging.getLogger(__name__)

LOGGED_PER_KIND = 3
"""Warnings logged per kind of dropped input; later ones go to the debug level (counted)."""


@dataclass(frozen=True)
class StepResult:
    """One processed scan: its detections (laser frame and odom), the tracks after it."""

    topic: str
    scan: Scan
    laser_pose: Pose  # the laser in odom at the scan's stamp
    detections: list[LaserDetection]  # laser frame, every detection with its score
    odom_detections: list[Detection]  # the same in odom, as the tracker took them
    tracks: list[Track]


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
        self.detector = detector if detector is not None else Detector.load(self.config.model)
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
        self.stationary = (self.config.odometry.source == "stationary" if stationary is None
                           else stationary)
        o = self.config.odometry  # keep what a held scan may still need
        self.odom = OdometryBuffer(o, keep_s=max(5.0, self.config.reorder_window_s + o.max_gap_s
                                                 + o.tolerance_s + 1.0))
        self.counters: Counter[str] = Counter()
        self._histories: dict[str, ScanHistory] = {}
        self._frames: dict[str, str] = {}
        self._pending: list[tuple[float, int, str, Scan]] = []
        self._order = itertools.count()
        self._newest = -math.inf
        self._tracks: list[Track] = []

    # -- inputs -----------------------------------------------------------------------------

    def odometry(self, stamp: float, pose: Pose) -> list[StepResult]:
        """The robot base's pose in odom at `stamp`; returns the scans it lets through."""
        try:
            jumped, why = self.odom.add(float(stamp), pose)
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

    def scan(self, topic: str, scan: Scan) -> list[StepResult]:
        """One laser scan; returns the scans processed now (in stamp order)."""
        self.counters["scans"] += 1
        heapq.heappush(self._pending, (scan.stamp, next(self._order), topic, scan))
        self._newest = max(self._newest, scan.stamp)
        return self._release(final=False)

    def flush(self) -> list[StepResult]:
        """Process every held scan (the end of a log)."""
        return self._release(final=True)

    def reset(self) -> None:
        """Forget the tracks and every laser's temporal history (the odom frame jumped)."""
        self.tracker = Tracker(self.tracker.config)
        self._histories.clear()
        self._tracks = []
        self.counters["resets"] += 1

    @property
    def tracks(self) -> list[Track]:
        """The tracks after the last processed scan (confirmed and coasting)."""
        return list(self._tracks)

    # -- processing -------------------------------------------------------------------------

    def _release(self, final: bool) -> list[StepResult]:
        out = []
        window = self.config.reorder_window_s
        while self._pending:
            stamp = self._pending[0][0]
            if not final:
                if stamp > self._newest - window:
                    break  # interleaved lasers may still deliver an earlier scan
                if (not self.stationary and not self.odom.ready_for(stamp)
                        and stamp > self._newest - window - self.config.odometry.max_gap_s):
                    break  # its odometry may still come (waits at most max_gap_s of scans)
            _, _, topic, scan = heapq.heappop(self._pending)
            result = self._process(topic, scan)
            if result is not None:
                out.append(result)
        return out

    def drop(self, kind: str, message: str) -> None:
        """Count one refused input under `kind` and log why (warnings for the first few)."""
        self.counters[kind] += 1
        level = logging.WARNING if self.counters[kind] <= LOGGED_PER_KIND else logging.DEBUG
        log.log(level, "%s (%s #%d)", message, kind, self.counters[kind])

    def _laser_pose(self, topic: str, scan: Scan) -> Pose | None:
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        frame = self._frames.setdefault(topic, scan.frame_id)
        if scan.frame_id != frame:
            self.drop("frame_changed", f"{where}: frame '{scan.frame_id}', this laser's scans "
                                        f"were in '{frame}'; dropped")
            return None
        mount = self.mounts.get(topic)
        if mount is None:
            self.drop("no_mount", f"{where}: no mount for this laser (frame '{frame}'); give "
                                   f"it in the config or the log's /tf_static; dropped")
            return None
        if self.stationary:
            return mount
        base, why = self.odom.pose_at(scan.stamp)
        if base is None:
            self.drop("no_odometry", f"{where}: {why}; dropped")
            return None
        return compose(base, mount)

    def _process(self, topic: str, scan: Scan) -> StepResult | None:
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        if self.tracker.stamp is not None and scan.stamp < self.tracker.stamp:
            self.drop("late", f"{where}: older than the tracker's time "
                               f"{self.tracker.stamp:.6f} (past the reorder window); dropped")
            return None
        if self.tracker.source_stamps.get(topic) == scan.stamp:
            self.drop("repeated", f"{where}: repeats this laser's last stamp; dropped")
            return None
        pose = self._laser_pose(topic, scan)
        if pose is None:
            return None
        try:
            dets = self._detect(topic, scan, pose)
        except ValueError as exc:
            self.drop("bad_scan", f"{where}: {exc}; dropped")
            return None
        c, s = math.cos(pose[2]), math.sin(pose[2])
        odom = [Detection(pose[0] + c * d.x - s * d.y, pose[1] + s * d.x + c * d.y, d.score,
                          dict(d.probs), d.cls) for d in dets]
        fov = FieldOfView(pose[0], pose[1], pose[2], scan.angle_min, scan.angle_max,
                          scan.range_max, scan.range_min)
        tracks = self.tracker.step(scan.stamp, odom, False, (pose[0], pose[1]), source=topic,
                                   field_of_view=fov)
        self.counters["tracked"] += 1
        self._tracks = tracks
        return StepResult(topic, scan, pose, dets, odom, tracks)

    def _detect(self, topic: str, scan: Scan, pose: Pose) -> list[LaserDetection]:
        det = self.detector
        if not det.temporal:
            return det.detect(scan)
        history = self._histories.setdefault(topic, det.history())
        channels = history.step(scan, pose, det.config.cutout.padding_depth)
        return det.detect_batch([scan], [np.asarray(channels)])[0]
