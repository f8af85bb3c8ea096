"""A recorded log through the pipeline: its lasers, odometry and mounts found, its messages fed
in file order, and what the pipeline publishes written beside the input topics.

Mounts come from the log's ``/tf_static`` (and static-looking ``/tf``) chain base -> laser frame
where the config gives none; odometry from the config's source (`OdometryConfig.source`).
The output holds no wall-clock value: the same input gives the same bytes.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from drow_detect.data import ros_convert as rc
from drow_detect.data.mcap_io import (LASER_SCAN, ODOMETRY, TF_MESSAGE, McapLog, McapLogWriter,
                                      McapReadError, odometry_pose, transform_poses)
from drow_detect.poses import Pose, pose_in_tree
from drow_detect.scan import Scan
from drow_track.io_jsonl import track_record, write_jsonl
from fusion import messages as msgs
from fusion.messages import (DETECTIONS_PREFIX, DIAGNOSTICS_TOPIC, TRACK_MARKERS_TOPIC,  # noqa: F401
                             TRACK_POSES_TOPIC, TRACKS_TOPIC,  # replay.TRACKS_TOPIC etc. stay importable
                             detections_topic)
from fusion.config import FusionConfig
from fusion.pipeline import Pipeline, StepResult

log = logging.getLogger(__name__)

BASE_FRAMES = ("base_link", "base_footprint")
DIAGNOSTICS_PERIOD_S = 1.0


@dataclass
class LogPlan:
    """What a log gives the pipeline: lasers (topic -> frame), mounts, odometry source."""

    lasers: dict[str, str]
    mounts: dict[str, Pose]
    odometry: str  # "odometry" | "tf" | "scan_match" | "stationary"
    odometry_topic: str | None  # the Odometry topic; for scan_match, the matched laser's
    base_frame: str | None
    notes: list[str] = field(default_factory=list)


def _first_frames(mcap: McapLog, topics: list[str]) -> dict[str, str]:
    frames = {}
    for topic in topics:
        for _, _, m in mcap.messages([topic]):
            frames[topic] = m.header.frame_id
            break
    return frames


def _static_tree(mcap: McapLog) -> dict[str, tuple[str, Pose]]:
    """child -> (parent, pose) of the log's transforms that never change (/tf_static, and /tf
    edges with a single value), excluding the odometry edge."""
    present = [t for t in ("/tf_static", "/tf") if t in mcap.topics()]
    seen: dict[str, set[tuple[str, Pose]]] = {}
    try:
        for p in mcap.transforms(present):
            seen.setdefault(p.child, set()).add((p.parent, (round(p.x, 9), round(p.y, 9),
                                                            round(p.phi, 9))))
    except McapReadError as exc:  # a truncated log: the transforms read before its end
        log.warning("%s", exc)
    return {child: next(iter(v)) for child, v in seen.items() if len(v) == 1}


def plan_log(mcap: McapLog, config: FusionConfig) -> LogPlan:
    """The lasers, mounts and odometry source of `mcap` under `config` (errors name the log)."""
    topics = mcap.topics()
    scan_topics = [t for t, i in topics.items() if i.schema == LASER_SCAN]
    wanted = [laser.topic for laser in config.lasers] or scan_topics
    missing = [t for t in wanted if t not in scan_topics]
    if missing:
        raise ValueError(f"{mcap.path}: no LaserScan topic {missing}; it has {scan_topics}")
    if not wanted:
        raise ValueError(f"{mcap.path}: no LaserScan topic")
    frames = _first_frames(mcap, wanted)
    tree = _static_tree(mcap)
    framed = set(tree) | {parent for parent, _ in tree.values()}
    base = config.base_frame or next((b for b in BASE_FRAMES if b in framed), None)
    notes = []
    mounts: dict[str, Pose] = {}
    given = {laser.topic: laser.mount for laser in config.lasers if laser.mount is not None}
    for topic, frame in frames.items():
        if topic in given:
            mounts[topic] = given[topic]
            continue
        pose = pose_in_tree(tree, base, frame) if base else None
        if pose is not None:
            mounts[topic] = pose
        else:
            notes.append(f"{topic}: no mount (frame '{frame}' is not under a base frame in the "
                         f"log's /tf_static, and the config gives none): its scans are dropped")
    o = config.odometry
    if o.source == "scan_match":  # the laser fusion.Pipeline takes its motion from
        if not o.scan_match.topic and not config.lasers and len(wanted) > 1:
            raise ValueError(f"{mcap.path}: scan matching needs its laser among {wanted}: set "
                             f"odometry.scan_match.topic (or list the lasers in the config)")
        laser = o.scan_match.topic or wanted[0]
        which = "odometry.scan_match.topic" if o.scan_match.topic else "the first laser"
        if laser not in frames:
            raise ValueError(f"{mcap.path}: the scan-matching laser {laser} ({which}) has no "
                             f"scans in the log; the pipeline's lasers with scans: "
                             f"{list(frames)}")
        if laser not in mounts:
            raise ValueError(f"{mcap.path}: the scan-matching laser {laser} has no mount (give "
                             f"it in the config's lasers, or the log's /tf_static)")
        return LogPlan(frames, mounts, "scan_match", laser, base, notes)
    odom_topics = [t for t, i in topics.items() if i.schema == ODOMETRY]
    source, odom_topic = o.source, o.topic
    if source in ("auto", "odometry"):
        if odom_topic is None and len(odom_topics) > 1:
            raise ValueError(f"{mcap.path}: several Odometry topics {odom_topics}; choose one "
                             f"(odometry.topic in the config)")
        if odom_topic is None and len(odom_topics) == 1:
            odom_topic = odom_topics[0]
        if odom_topic is not None and odom_topic not in odom_topics:
            raise ValueError(f"{mcap.path}: no Odometry topic '{odom_topic}'; it has "
                             f"{odom_topics}")
        if odom_topic is not None:
            source = "odometry"
        elif source == "odometry":
            raise ValueError(f"{mcap.path}: choose the Odometry topic (odometry.topic); it has "
                             f"{odom_topics or 'none'}")
    if source == "auto":
        children = _odom_children(mcap, o.odom_frame) if "/tf" in topics else []
        has_tf = bool(children)
        if has_tf and base is None:
            base = children[0]
        source = "tf" if has_tf else "stationary"
        if source == "stationary":
            notes.append("no odometry in the log: the robot is taken to stand still "
                         "(odom = base)")
    if source == "tf" and base is None:
        children = _odom_children(mcap, o.odom_frame)
        if not children:
            raise ValueError(f"{mcap.path}: odometry from /tf, but /tf has no "
                             f"'{o.odom_frame}' -> base transform")
        base = children[0]
    return LogPlan(frames, mounts, source, odom_topic, base, notes)


def _odom_children(mcap: McapLog, odom_frame: str) -> list[str]:
    """The frames /tf gives as children of the odometry frame (the robot base), first seen
    first; what a truncated log held before its end."""
    out: list[str] = []
    try:
        for p in mcap.transforms(["/tf"]):
            if p.parent == odom_frame and p.child not in out:
                out.append(p.child)
                break
    except McapReadError:
        pass
    return out


@dataclass
class ReplayStats:
    messages: int = 0
    copied: int = 0
    results: int = 0


class Replay:
    """Feeds one log through a pipeline and writes the output log (and tracks JSON Lines)."""

    def __init__(self, mcap: McapLog, config: FusionConfig, pipeline: Pipeline,
                 plan: LogPlan) -> None:
        self.mcap, self.config, self.pipe, self.plan = mcap, config, pipeline, plan
        self.classes = list(pipeline.tracker.config.classes.names)
        self.stats = ReplayStats()
        self._next_diag: float | None = None
        self._seq: dict[str, int] = {}  # per laser topic, the index of its next scan
        self.picture = None  # a fusion.plot.RunPicture to feed, if any

    def run(self, writer: McapLogWriter, jsonl=None, progress=None) -> None:
        """Every message of the log: copied, and fed to the pipeline; outputs written."""
        for results in self.results(writer, progress):
            self._publish(writer, jsonl, results)
        self.finish(writer, jsonl)

    def results(self, copy_to: McapLogWriter | None = None, progress=None,
                detections: Mapping[tuple[str, float], list] | None = None
                ) -> Iterator[list[StepResult]]:
        """The pipeline's results after each message of the log, in file order (each message
        first copied to `copy_to`, if given). `detections`: (laser topic, stamp) -> the
        laser-frame detections of that scan from an earlier run, given to the pipeline
        instead of running the detector again. The held scans are left to `finish`/`flush`."""
        plan = self.plan
        needed = set(plan.lasers) | {"/tf"} | ({plan.odometry_topic} if plan.odometry_topic
                                               else set())
        for record in self.mcap.records(decode=needed):
            self.stats.messages += 1
            if copy_to is not None:
                copy_to.copy(record)  # as stored: no decoding and re-encoding
                self.stats.copied += 1
            topic, m, log_time = record.topic, record.decoded, record.message.log_time
            schema = record.schema.name if record.schema else ""
            results: list[StepResult] = []
            if topic in plan.lasers:
                seq = self._seq.get(topic, 0)
                self._seq[topic] = seq + 1
                try:
                    scan = Scan.from_ros(m, seq=seq)
                except ValueError as exc:
                    self.pipe.drop("bad_scan", f"{topic} message at {log_time / 1e9:.6f}: "
                                                f"{exc}; dropped")
                    continue
                cached = None if detections is None else detections.get((topic, scan.stamp))
                results = self.pipe.scan(topic, scan, cached)
                if progress is not None:
                    progress.update(1)
            elif plan.odometry == "odometry" and topic == plan.odometry_topic:
                p = odometry_pose(m)
                results = self.pipe.odometry(p.stamp, (p.x, p.y, p.phi))
            elif plan.odometry == "tf" and schema == TF_MESSAGE and topic == "/tf":
                for p in transform_poses(m):
                    if p.parent == self.config.odometry.odom_frame and p.child == plan.base_frame:
                        results += self.pipe.odometry(p.stamp, (p.x, p.y, p.phi))
            yield results

    def finish(self, writer: McapLogWriter, jsonl=None) -> None:
        """Process the held scans (the log's end, or the last readable message)."""
        self._publish(writer, jsonl, self.pipe.flush())

    def _publish(self, writer: McapLogWriter, jsonl, results: list[StepResult]) -> None:
        odom = self.config.odometry.odom_frame
        sizes = self.config.object_radius_m
        for r in results:
            stamp, ns = r.scan.stamp, rc.stamp_to_ns(r.scan.stamp)
            self.stats.results += 1
            if self.picture is not None:
                self.picture.add(r)
            writer.write(detections_topic(r.topic), msgs.POINT_CLOUD2,
                         msgs.detections_cloud(stamp, r.scan.frame_id, r.detections,
                                               self.classes), stamp, ns)
            writer.write(TRACKS_TOPIC, msgs.POINT_CLOUD2,
                         msgs.tracks_cloud(stamp, odom, r.tracks, self.classes, sizes), stamp, ns)
            writer.write(TRACK_POSES_TOPIC, msgs.POSE_ARRAY,
                         msgs.tracks_pose_array(stamp, odom, r.tracks), stamp, ns)
            writer.write(TRACK_MARKERS_TOPIC, msgs.MARKER_ARRAY,
                         msgs.tracks_markers(stamp, odom, r.tracks, self.classes, sizes),
                         stamp, ns)
            if jsonl is not None:
                rec = track_record(r.scan.seq or 0, stamp, r.tracks)
                write_jsonl(jsonl, {**rec, "laser": r.topic})
            if self._next_diag is None or stamp >= self._next_diag:
                self._next_diag = stamp + DIAGNOSTICS_PERIOD_S
                values = {k: int(v) for k, v in sorted(self.pipe.counters.items())}
                values["degraded_clusters"] = int(self.pipe.tracker.degraded_clusters)
                values["tracks"] = len(r.tracks)
                writer.write(DIAGNOSTICS_TOPIC, msgs.DIAGNOSTIC_ARRAY,
                             msgs.diagnostics(stamp, "drow_track: pipeline", "drow-run", values),
                             stamp, ns)
