"""`drow-node`: the perception pipeline as a ROS 2 Jazzy managed lifecycle node.

    drow-node --ros-args --params-file config/ros2.yaml [-p name:=value ...]
    drow-node --autostart --ros-args ...     # configure and activate at once (no lifecycle manager)

The node is thin (as Nav2's are): it declares its parameters, converts messages, calls
`fusion.Pipeline` and publishes what `drow-run` writes to MCAP, on the same topics.
Lifecycle: configure reads the parameters and loads the detector model and tracker (seconds);
activate creates the publishers, the subscriptions (LaserScan: sensor-data QoS; Odometry, or
none in stationary mode), the worker thread and the diagnostics timer; deactivate removes them
again; cleanup forgets the pipeline.

No backlog: the subscription callbacks only convert and check a scan and put it in its laser's
slot, where a newer scan replaces one not yet processed (counted `superseded<topic>`). One
worker thread takes the slot with the oldest stamp (the lasers' order), so a slow scan delays no
later one of the other lasers by more than itself. Bad messages (no valid return, a changed beam
count or geometry, a LaserScan the pipeline refuses, stamps going back, odometry jumps) are
logged (throttled per kind), counted in `/diagnostics` and skipped; the node goes on. A clock
going back by more than RESTART_BACK_S (a log replayed in a loop, a simulator restarted) starts
a fresh pipeline with the loaded model (counted `time_jumped_back`).

Mounts come from the parameters (`laser_mounts`) or, with `mounts_from: tf`, from /tf_static
and /tf as on a real robot: each laser's pose is its scans' frame in `base_frame` through the
transforms received (every edge but the odometry one; until it is known that laser's scans are
dropped and counted `no_mount`; a mount that changes, a laser on a moving joint, is counted
`mount_changed` and followed).
`odometry_source: tf` takes the odometry from /tf's `odom_frame` -> `base_frame`; `scan_match`
from one laser's own scans (`fusion.scan_odometry`, a robot without wheel odometry; the
`fusion_config`'s `odometry.scan_match.topic`, else the first of `laser_topics`). Both
TF uses need the `tf2_msgs` message package, which has no wheel: `python
tools/build_tf2_msgs.py` generates and builds it into the virtualenv (the README's set-up does).
"""

from __future__ import annotations

import argparse
import logging
import math
import statistics
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleState, Node, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import LaserScan, PointCloud2
from geometry_msgs.msg import PoseArray
from visualization_msgs.msg import MarkerArray

from drow_detect.data.mcap_io import odometry_pose, transform_poses
from drow_detect.poses import Pose, pose_in_tree
from drow_detect.scan import Scan
from fusion import messages as msgs
from fusion.messages import (DIAGNOSTICS_TOPIC, TRACK_MARKERS_TOPIC,
                             TRACK_POSES_TOPIC, TRACKS_TOPIC, detections_topic)
from fusion.config import FusionConfig, LaserConfig, load_fusion_config
from fusion.heap_trim import HeapTrimmer
from fusion.ros_messages import to_ros
from fusion.settled import RELEARN_AFTER, Settled

NODE_NAME = "drow_node"
# The topics are drow-run's (fusion.messages), so a planner reads a replay and the node alike.

RESTART_BACK_S = 2.0
"""An input stamp this far behind the newest one seen means the clock restarted: new pipeline."""
LOG_EVERY_S = 5.0
"""Bad messages of one kind are logged at most once per this many seconds (with their count)."""
TRACKS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ODOMETRY_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
"""Best effort matches any Odometry publisher; a lost message is interpolated over."""
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""As tf2's listeners: /tf_static is latched (a node started later still gets the mounts)."""
TF2_MISSING = ("needs the tf2_msgs message package, which has no wheel: run "
               "`python tools/build_tf2_msgs.py` in this virtualenv (the README's set-up)")

_DEFAULTS = FusionConfig()


@dataclass(frozen=True)
class Param:
    """One declared parameter: default (equal to config/ros2.yaml), meaning, range."""

    default: Any
    description: str
    range: tuple[float, float] | None = None


PARAMETERS: dict[str, Param] = {
    "fusion_config": Param("", "pipeline YAML (fusion.yaml) for what the parameters do not set "
                               "(footprint, deskew, object radii, odometry tolerances); '' = the "
                               "shipped config/fusion.yaml. Its lasers, odometry source/topic/"
                               "frame, model, precision, tracker_config and reorder window are "
                               "replaced by the parameters"),
    "laser_topics": Param(["/scan"], "the sensor_msgs/LaserScan topics, one per laser"),
    "laser_mounts": Param([0.0, 0.0, 0.0], "each laser's mount in the base frame, 3 numbers "
                                           "per laser in laser_topics order: x, y (m), yaw (rad)"),
    "mounts_from": Param("parameters", "'parameters' (laser_mounts) or 'tf' (each laser's scan "
                                       "frame in base_frame, from /tf_static and /tf)"),
    "base_frame": Param("base_link", "the robot base frame in TF (mounts_from or "
                                     "odometry_source tf)"),
    "odometry_source": Param("odometry", "'odometry' (nav_msgs/Odometry on odometry_topic), "
                                         "'tf' (odom_frame -> base_frame on /tf), "
                                         "'scan_match' (laser odometry from one laser's "
                                         "scans: fusion_config's odometry.scan_match.topic, "
                                         "else the first of laser_topics) or "
                                         "'stationary' (the robot stands still: odom = base)"),
    "odometry_topic": Param("/odom", "the nav_msgs/Odometry topic (odometry_source odometry)"),
    "odom_frame": Param(_DEFAULTS.odometry.odom_frame, "the fixed frame of the tracks"),
    "model": Param("", "detector checkpoint; '' = the shipped default model"),
    "tracker_config": Param("", "tracker YAML; '' = config/tracker.yaml (or built-in defaults)"),
    "precision": Param(_DEFAULTS.precision, "detector arithmetic: auto, float32 or bfloat16"),
    "reorder_window_s": Param(_DEFAULTS.reorder_window_s, "scans are held this long (stamp "
                                                          "time) so interleaved lasers reach the "
                                                          "tracker in stamp order", (0.0, 2.0)),
    "diagnostics_period_s": Param(1.0, "period of /diagnostics (node clock)", (0.1, 60.0)),
    "heap_trim_period_s": Param(1.0, "give the C heap's freed pages back to the OS at most "
                                     "this often (s, monotonic clock), between scans (glibc "
                                     "malloc_trim, about 2 ms), so resident memory stays flat; "
                                     "0 = never", (0.0, 3600.0)),
}


def declare_parameters(node: Node) -> None:
    """Declare every parameter of PARAMETERS with its description and range."""
    for name, p in PARAMETERS.items():
        d = ParameterDescriptor(description=p.description)
        if p.range is not None:
            d.floating_point_range = [FloatingPointRange(from_value=p.range[0],
                                                         to_value=p.range[1], step=0.0)]
        if isinstance(p.default, list):
            d.type = (ParameterType.PARAMETER_STRING_ARRAY if isinstance(p.default[0], str)
                      else ParameterType.PARAMETER_DOUBLE_ARRAY)
        node.declare_parameter(name, p.default, d)


def fusion_config(values: dict[str, Any]) -> FusionConfig:
    """The pipeline config of the node's parameter values; ValueError names the parameter."""
    topics = list(values["laser_topics"])
    mounts = [float(v) for v in values["laser_mounts"]]
    if not topics or any(not t.startswith("/") for t in topics):
        raise ValueError(f"parameter laser_topics must list absolute topics, got {topics}")
    from_tf = values["mounts_from"] == "tf"
    if values["mounts_from"] not in ("parameters", "tf"):
        raise ValueError(f"parameter mounts_from must be 'parameters' or 'tf', got "
                         f"'{values['mounts_from']}'")
    if not from_tf and len(mounts) != 3 * len(topics):
        raise ValueError(f"parameter laser_mounts must hold 3 numbers (x, y, yaw) per laser of "
                         f"laser_topics ({len(topics)} lasers: {3 * len(topics)} numbers), "
                         f"got {len(mounts)}")
    source = values["odometry_source"]
    if source not in ("odometry", "tf", "scan_match", "stationary"):
        raise ValueError(f"parameter odometry_source must be 'odometry', 'tf', 'scan_match' or "
                         f"'stationary', got '{source}'")
    if (from_tf or source == "tf") and not values["base_frame"]:
        raise ValueError("parameter base_frame must name the robot's base frame in TF")
    base = load_fusion_config(values["fusion_config"] or None)
    try:
        lasers = tuple(LaserConfig(topic=t, mount=None if from_tf else tuple(mounts[3 * i:3 * i + 3]),
                                   mask_deg=next((x.mask_deg for x in base.lasers
                                                  if x.topic == t), ()))
                       for i, t in enumerate(topics))
        odometry = type(base.odometry)(**{**dict(base.odometry), "source": source,
                                          "topic": values["odometry_topic"] or None,
                                          "odom_frame": values["odom_frame"]})
    except ValueError as exc:
        raise ValueError(f"parameters laser_topics/laser_mounts/odometry_*: {exc}") from None
    fields = {"lasers": lasers, "odometry": odometry, "model": values["model"] or None,
              "base_frame": values["base_frame"] or None,
              "tracker_config": values["tracker_config"] or None,
              "precision": values["precision"],
              "reorder_window_s": float(values["reorder_window_s"])}
    try:  # validated as a whole, so wrong values are refused with the field named
        return FusionConfig(**{**{k: getattr(base, k) for k in FusionConfig.model_fields},
                               **fields})
    except ValueError as exc:
        raise ValueError(f"parameters: {exc}") from None


class DrowNode(Node):
    """The managed lifecycle node (see the module doc)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        declare_parameters(self)
        self.pipe = None  # a fusion.Pipeline once configured
        self.config: FusionConfig | None = None
        self._pubs: dict[str, Any] = {}
        self._subs: list[Any] = []
        self._timer = None
        self._worker: threading.Thread | None = None
        self._stop = threading.Event()
        self._cv = threading.Condition()
        self._latest: dict[str, tuple[Scan, float]] = {}  # laser -> newest unprocessed scan
        self._relearnt: set[str] = set()  # lasers whose frame or geometry the node just relearnt
        self._odom: deque[tuple[float, tuple[float, float, float]]] = deque()
        self._geometry: Settled[tuple[int, float, float]] = Settled()  # laser -> its beams
        self._tree: dict[str, tuple[str, Pose]] = {}  # TF: child -> (parent, pose), no odometry
        self._frames: Settled[str] = Settled()  # laser topic -> its scans' frame
        self._mounts: dict[str, Pose] = {}  # laser topic -> its mount found in TF
        self._mount_updates: list[tuple[str, Pose]] = []
        self.counts: Counter[str] = Counter()  # the node's own counters (bad messages, drops)
        self._pipe_counts: dict[str, int] = {}  # a snapshot of the pipeline's, after each step
        self._newest_input = float("-inf")
        self._last_logged: dict[str, tuple[float, int]] = {}
        self._latency: list[float] = []
        self._work: list[float] = []
        self._tracks = 0
        self._trimmer: HeapTrimmer | None = None

    # -- lifecycle --------------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read the parameters, load the detector model and the tracker."""
        values = {n: self.get_parameter(n).value for n in PARAMETERS}
        try:
            self.config = fusion_config(values)
            from fusion.pipeline import Pipeline  # lazily: loads torch

            self.pipe = Pipeline(self.config, stationary=values["odometry_source"] == "stationary")
        except (ValueError, OSError, RuntimeError) as exc:
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(
            f"configured: lasers {[x.topic for x in self.config.lasers]}, odometry "
            f"{values['odometry_source']}, detector in {self.pipe.detector.precision}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Create the publishers, subscriptions, worker and diagnostics timer."""
        cfg = self.config
        assert cfg is not None
        self._pubs = {TRACKS_TOPIC: self.create_publisher(PointCloud2, TRACKS_TOPIC, TRACKS_QOS),
                      TRACK_POSES_TOPIC: self.create_publisher(PoseArray, TRACK_POSES_TOPIC,
                                                               TRACKS_QOS),
                      TRACK_MARKERS_TOPIC: self.create_publisher(MarkerArray, TRACK_MARKERS_TOPIC,
                                                                 10),
                      DIAGNOSTICS_TOPIC: self.create_publisher(DiagnosticArray,
                                                               DIAGNOSTICS_TOPIC, 10)}
        for laser in cfg.lasers:
            topic = detections_topic(laser.topic)
            self._pubs[topic] = self.create_publisher(PointCloud2, topic, qos_profile_sensor_data)
            self._subs.append(self.create_subscription(
                LaserScan, laser.topic, lambda m, t=laser.topic: self._on_scan(t, m),
                qos_profile_sensor_data))
        if self._uses_tf():
            try:
                from tf2_msgs.msg import TFMessage
            except ImportError:
                self.get_logger().error(f"mounts_from/odometry_source 'tf' {TF2_MISSING}")
                self._teardown()
                return TransitionCallbackReturn.FAILURE
            self._subs.append(self.create_subscription(
                TFMessage, "/tf_static", lambda m: self._on_tf(m), TF_STATIC_QOS))
            self._subs.append(self.create_subscription(
                TFMessage, "/tf", lambda m: self._on_tf(m), TF_QOS))
        if cfg.odometry.source == "odometry":
            self._subs.append(self.create_subscription(Odometry, cfg.odometry.topic,
                                                       self._on_odometry, ODOMETRY_QOS))
        self._stop.clear()
        self._trimmer = HeapTrimmer(float(self.get_parameter("heap_trim_period_s").value))
        self._worker = threading.Thread(target=self._work_loop, name="drow-worker", daemon=True)
        self._worker.start()
        period = float(self.get_parameter("diagnostics_period_s").value)
        self._timer = self.create_timer(period, self._publish_diagnostics)
        self.get_logger().info(
            f"active: subscribed to {[x.topic for x in cfg.lasers]}, publishing "
            f"{TRACKS_TOPIC} (+ /poses, /markers), {detections_topic('<laser topic>')} and "
            f"{DIAGNOSTICS_TOPIC} (every {period:g} s)")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Remove the subscriptions, worker, timer and publishers (the pipeline stays)."""
        self._teardown()
        self.get_logger().info(f"deactivated: {self._totals()}")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Forget the pipeline and the counters."""
        self._teardown()
        self.pipe, self.config = None, None
        self.counts.clear()
        self._pipe_counts, self._geometry = {}, Settled()
        self._tree, self._frames, self._mounts = {}, Settled(), {}
        self._newest_input = float("-inf")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop everything (from any state)."""
        self._teardown()
        self.get_logger().info(f"shut down: {self._totals()}")
        return TransitionCallbackReturn.SUCCESS

    def _totals(self) -> str:
        """What the node did so far, for the log: the pipeline's and the node's own counters."""
        pipe = {k: v for k, v in sorted(self._pipe_counts.items()) if v}
        with self._cv:  # the worker may still be counting (a join that timed out)
            counts = dict(self.counts)
        own = {k: v for k, v in sorted(counts.items()) if v}
        return f"pipeline {pipe or 'nothing yet'}, node {own or 'no problems counted'}"

    def _teardown(self) -> None:
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._stop.set()
        with self._cv:
            self._cv.notify_all()
        if self._worker is not None:
            self._worker.join(timeout=10.0)
            self._worker = None
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        for pub in self._pubs.values():
            self.destroy_publisher(pub)
        self._pubs = {}
        with self._cv:
            self._latest.clear()
            self._relearnt.clear()
            self._odom.clear()
            self._mount_updates.clear()
        self._mounts.clear()  # sent again to the pipeline once active (the tree stays)

    def _uses_tf(self) -> bool:
        return bool(self.config) and (self.get_parameter("mounts_from").value == "tf"
                                      or self.config.odometry.source == "tf")

    # -- intake (executor thread): convert, check, put in the slot ---------------------------

    def bad(self, kind: str, message: str) -> None:
        """Count a refused message under `kind`; log it at most every LOG_EVERY_S per kind."""
        with self._cv:
            self.counts[kind] += 1
            n = self.counts[kind]
        last, at_n = self._last_logged.get(kind, (float("-inf"), 0))
        now = time.monotonic()
        if now - last >= LOG_EVERY_S:
            self._last_logged[kind] = (now, n)
            more = f" ({n - at_n - 1} more since the last report)" if n - at_n > 1 else ""
            self.get_logger().warning(f"{message} [{kind} #{n}]{more}")

    def _on_scan(self, topic: str, msg: LaserScan) -> None:
        received = time.monotonic()
        try:
            scan = Scan.from_ros(msg)
        except ValueError as exc:
            self.bad("bad_scan", f"{topic}: {exc}; dropped")
            return
        where = f"{topic} scan at stamp {scan.stamp:.6f}"
        if not scan.valid.any():
            self.bad("no_returns", f"{where}: no valid return (all {scan.n_beams} ranges NaN, "
                                   f"inf or outside [range_min, range_max]); dropped")
            return
        geometry = (scan.n_beams, round(scan.angle_min, 6), round(scan.angle_increment, 9))
        gv = self._geometry.check(topic, geometry)
        if not gv.ok:
            first = gv.settled
            kind = "beam_count_changed" if geometry[0] != first[0] else "geometry_changed"
            self.bad(kind, f"{where}: {geometry[0]} beams from {geometry[1]:.4f} rad by "
                           f"{geometry[2]:.6f}, this laser's are {first[0]} from "
                           f"{first[1]:.4f} by {first[2]:.6f}; dropped")
            return
        if gv.relearned is not None:
            old = gv.relearned
            self.bad("geometry_relearned", f"{where}: this laser's last {RELEARN_AFTER} scans "
                                           f"all had {geometry[0]} beams from "
                                           f"{geometry[1]:.4f} rad by {geometry[2]:.6f}, not "
                                           f"its first scans' {old[0]} from {old[1]:.4f} by "
                                           f"{old[2]:.6f}: taken as its geometry from now")
        if not self._check_time(scan.stamp, where):
            return
        fv = self._frames.check(topic, scan.frame_id)
        if not fv.ok:
            self.bad("frame_changed", f"{where}: frame '{scan.frame_id}', this laser's is "
                                      f"'{fv.settled}'; dropped")
            return
        if fv.relearned is not None:
            self.bad("frame_relearned", f"{where}: this laser's last {RELEARN_AFTER} scans "
                                        f"were all in frame '{fv.settled}', not "
                                        f"'{fv.relearned}': taken as its frame from now")
            self._mounts.pop(topic, None)  # the new frame's mount, from TF (just below)
        if topic not in self._mounts and self.get_parameter("mounts_from").value == "tf":
            self._look_up_mounts()
        with self._cv:
            if gv.relearned is not None or fv.relearned is not None:
                self._relearnt.add(topic)  # the pipeline adopts it with this laser's next step
            self.counts[f"received{topic}"] += 1
            if topic in self._latest:
                self.counts[f"superseded{topic}"] += 1
            self._latest[topic] = (scan, received)
            self._cv.notify()

    def _on_odometry(self, msg: Odometry) -> None:
        try:
            p = odometry_pose(msg)
        except (AttributeError, ValueError) as exc:
            self.bad("odometry_refused", f"odometry message refused: {exc}")
            return
        if not self._check_time(p.stamp, f"odometry at stamp {p.stamp:.6f}"):
            return
        with self._cv:
            self._odom.append((p.stamp, (p.x, p.y, p.phi)))
            self._cv.notify()

    def _on_tf(self, msg: Any) -> None:
        """/tf and /tf_static: the odometry edge (odometry_source tf) goes to the pipeline as
        odometry; every other edge joins the tree the lasers' mounts are looked up in."""
        cfg = self.config
        odom_edge = (cfg.odometry.odom_frame, cfg.base_frame) if cfg.odometry.source == "tf" \
            else None
        try:
            poses = transform_poses(msg)
        except (AttributeError, ValueError) as exc:
            self.bad("tf_refused", f"TF message refused: {exc}")
            return
        changed = False
        for p in poses:
            if not all(math.isfinite(v) for v in (p.x, p.y, p.phi)):
                self.bad("tf_refused", f"TF {p.parent} -> {p.child} at stamp {p.stamp:.6f}: "
                                       f"not finite; refused")
                continue
            if (p.parent, p.child) == odom_edge:
                if self._check_time(p.stamp, f"odometry (/tf) at stamp {p.stamp:.6f}"):
                    with self._cv:
                        self._odom.append((p.stamp, (p.x, p.y, p.phi)))
                        self._cv.notify()
            elif p.child != cfg.base_frame or p.parent != cfg.odometry.odom_frame:
                edge = (p.parent, (p.x, p.y, p.phi))
                changed |= self._tree.get(p.child) != edge
                self._tree[p.child] = edge
        if changed and self.get_parameter("mounts_from").value == "tf":
            self._look_up_mounts()

    def _look_up_mounts(self) -> None:
        """Each laser whose frame is known: its pose in base_frame through the TF tree; a new
        or changed one goes to the worker."""
        base = self.config.base_frame
        for topic, frame in self._frames.items():
            pose = pose_in_tree(self._tree, base, frame)
            if pose is None or self._mounts.get(topic) == pose:
                continue
            if topic in self._mounts:  # a laser on a moving joint: counted, logged throttled
                self.bad("mount_changed", f"{topic}: its mount in TF changed from "
                                          f"{self._mounts[topic]} to {pose}")
            else:
                self.get_logger().info(f"{topic}: mount from TF ({frame} in {base}): x "
                                       f"{pose[0]:.3f} m, y {pose[1]:.3f} m, yaw {pose[2]:.4f} rad")
            self._mounts[topic] = pose
            with self._cv:
                self._mount_updates.append((topic, pose))

    def _check_time(self, stamp: float, where: str) -> bool:
        """False for a stamp that is not finite; a clock that went back by RESTART_BACK_S
        asks the worker for a fresh pipeline (everything queued before is dropped)."""
        if not stamp == stamp or stamp in (float("inf"), float("-inf")):
            self.bad("bad_stamp", f"{where}: stamp not finite; dropped")
            return False
        with self._cv:
            back = stamp < self._newest_input - RESTART_BACK_S
            self._newest_input = stamp if back else max(self._newest_input, stamp)
            if back:
                self._latest.clear()
                self._odom.clear()
                self._odom.append((float("nan"), (0.0, 0.0, 0.0)))  # the restart marker
        if back:
            self.bad("time_jumped_back", f"{where}: the clock went back over {RESTART_BACK_S:g} "
                                         f"s: tracks and histories start afresh")
        return True

    # -- worker thread: the pipeline and the publishers -------------------------------------

    def _work_loop(self) -> None:
        while not self._stop.is_set():
            with self._cv:
                while not self._stop.is_set() and not self._latest and not self._odom:
                    self._cv.wait(0.5)
                if self._stop.is_set():
                    return
                work = self._take()
            try:
                self._step(*work)
            except Exception as exc:  # noqa: BLE001 - one bad step must not stop the node
                self.bad("step_failed", f"processing failed: {type(exc).__name__}: {exc}")
            if self._trimmer is not None:
                with self._cv:
                    idle = not self._latest  # no scan waits (else only an overdue trim)
                self._trimmer.maybe_trim(idle)

    def _take(self) -> tuple[list, tuple[str, Scan, float] | None, list[tuple[str, Pose]], bool]:
        """What one step takes (under `_cv`): the odometry and mount updates that came, and the
        oldest-stamped laser's newest scan with whether the node relearnt that laser."""
        odoms = list(self._odom)
        self._odom.clear()
        mounts, self._mount_updates = self._mount_updates, []
        item, relearnt = None, False
        if self._latest:
            topic = min(self._latest, key=lambda t: self._latest[t][0].stamp)
            item = (topic, *self._latest.pop(topic))
            relearnt = topic in self._relearnt
            self._relearnt.discard(topic)
        return odoms, item, mounts, relearnt

    def _step(self, odoms: list, item: tuple[str, Scan, float] | None,
              mounts: Sequence[tuple[str, Pose]] = (), relearnt: bool = False) -> None:
        """One step of the pipeline: mounts, odometry, then at most one scan (`relearnt`: the
        node relearnt its laser's frame or geometry, which the pipeline adopts first)."""
        pipe = self.pipe
        for topic, pose in mounts:
            try:
                pipe.set_mount(topic, pose)
            except ValueError as exc:  # never a step lost to one bad mount
                self.bad("mount_refused", f"{topic}: {exc}")
        results = []
        for stamp, pose in odoms:
            if stamp != stamp:  # the restart marker
                from fusion.pipeline import Pipeline

                self.pipe = pipe = Pipeline(self.config, detector=pipe.detector,
                                            stationary=pipe.stationary, mounts=pipe.mounts)
                results = []
                continue
            results += pipe.odometry(stamp, pose)
        t0 = time.monotonic()
        if item is not None:
            if relearnt:
                pipe.adopt_laser(item[0], item[1])
            results += pipe.scan(item[0], item[1])
        self._publish(results)
        if item is not None:
            self._work.append(time.monotonic() - t0)
        self._pipe_counts = dict(pipe.counters)
        self._tracks = len(pipe.tracks)

    def _publish(self, results: Sequence[Any]) -> None:
        """One step's results, the planner's messages first: every result's tracks cloud and
        poses go out (each taking its latency) before any per-laser detections or RViz markers
        are built."""
        cfg, pubs = self.config, self._pubs
        if not pubs or not results:
            return
        classes = list(self.pipe.tracker.config.classes.names)
        odom, sizes = cfg.odometry.odom_frame, cfg.object_radius_m
        with self._cv:
            for r in results:
                self.counts[f"tracked{r.topic}"] += 1
        for r in results:
            stamp = r.scan.stamp
            pubs[TRACKS_TOPIC].publish(to_ros(msgs.POINT_CLOUD2, msgs.tracks_cloud(
                stamp, odom, r.tracks, classes, sizes)))
            pubs[TRACK_POSES_TOPIC].publish(to_ros(msgs.POSE_ARRAY, msgs.tracks_pose_array(
                stamp, odom, r.tracks)))
            self._latency.append(self.get_clock().now().nanoseconds * 1e-9 - stamp)
        for r in results:
            stamp = r.scan.stamp
            pubs[detections_topic(r.topic)].publish(to_ros(
                msgs.POINT_CLOUD2, msgs.detections_cloud(stamp, r.scan.frame_id, r.detections,
                                                         classes)))
            pubs[TRACK_MARKERS_TOPIC].publish(to_ros(msgs.MARKER_ARRAY, msgs.tracks_markers(
                stamp, odom, r.tracks, classes, sizes)))

    def _publish_diagnostics(self) -> None:
        """Counters, rates, latency (node clock - scan stamp) and work time since the last."""
        pub = self._pubs.get(DIAGNOSTICS_TOPIC)
        if pub is None:
            return
        with self._cv:
            counts = dict(self.counts)
        latency, self._latency = self._latency, []
        work, self._work = self._work, []
        values: dict[str, float | int | str] = dict(sorted({**self._pipe_counts,
                                                            **counts}.items()))
        values["tracks"] = self._tracks
        values["published"] = len(latency)
        if self._trimmer is not None:
            values["heap_trims"] = self._trimmer.trims
        if latency:
            ms = sorted(1e3 * v for v in latency)
            values["latency_ms_median"] = round(statistics.median(ms), 3)
            values["latency_ms_p95"] = round(ms[min(len(ms) - 1, int(0.95 * len(ms)))], 3)
        if work:
            values["work_ms_median"] = round(1e3 * statistics.median(work), 3)
        bad = sum(v for k, v in counts.items()
                  if not k.startswith(("received", "superseded", "tracked")))
        level, message = (1, f"{bad} bad messages so far") if bad else (0, "")
        now = self.get_clock().now().nanoseconds * 1e-9
        pub.publish(to_ros(msgs.DIAGNOSTIC_ARRAY, msgs.diagnostics(
            now, "drow_track: pipeline", "drow-node", values, level, message)))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-node", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--autostart", action="store_true",
                   help="configure and activate at start (else: a lifecycle manager does)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ["drow-node", *argv])
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    rclpy.init(args=argv)
    try:
        node = DrowNode()
    except ParameterException as exc:  # a value of the wrong type or out of its range
        hint = (" (a floating-point parameter needs a decimal point: write 1.0, not 1)"
                if "of type 'INTEGER', expecting type 'DOUBLE'" in str(exc) else "")
        print(f"drow-node: error: {exc}{hint}", file=sys.stderr)
        rclpy.shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if args.autostart:
            if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                print("drow-node: error: configure failed (see the log above)", file=sys.stderr)
                return 2
            node.trigger_activate()
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node._teardown()
        executor.shutdown()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
