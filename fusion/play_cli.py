"""`drow-play`: publish a recorded MCAP log's topics over ROS 2 at their recorded timing.

    drow-play LOG.mcap [--rate R] [--clock] [--loop] [--restamp] [--topics T ...] [-q]

Every topic whose message type has an installed rclpy class is published (the others are named
once and skipped; `tf2_msgs`, for /tf and /tf_static, has no wheel: `python
tools/build_tf2_msgs.py` builds it), each message at its log time
relative to the first, divided by `--rate`. `--clock` also publishes `/clock`
(rosgraph_msgs/Clock) with each message's log time, for nodes with `use_sim_time`. `--loop`
starts again at the end.

Headers keep the log's recorded stamps, unless `--restamp`: then every message with a
`std_msgs/Header` (its top-level `header`: LaserScan, Odometry, PoseArray, ...; each transform's
of a TFMessage) gets
`header.stamp` = its publish time on the wall clock (as a live driver stamps it), so a node's
latency is measured from the stamp (`benchmarks/node.py`). The messages of one recorded instant
(a scan and the odometry logged with it) share one stamp, the wall time of the first of them,
so a node pairs them as in the log; `--clock` then publishes that time too, and `--loop` never
goes back in time. Messages are decoded with `McapLog` and filled into rclpy objects by
`fusion.ros_messages` (no ROS install needed); `ros2 bag play` of the same file works too.
QoS: reliable, depth 100 (any subscriber matches, best effort included); /tf_static also
transient local, as tf2's static broadcaster (a node started later still gets the mounts).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from drow_detect.data import ros_convert as rc
from drow_detect.data.mcap_io import McapLog, McapReadError
from drow_detect.outputs import one_line
from fusion.ros_messages import message_class, to_ros

PLAY_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
STATIC_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-play", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="MCAP log (ROS 2 CDR messages)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1: real time)")
    p.add_argument("--clock", action="store_true", help="publish /clock (for use_sim_time)")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.add_argument("--restamp", action="store_true",
                   help="header.stamp = the publish time (wall clock) instead of the log's "
                        "stamp (messages of one recorded instant share one); /clock too")
    p.add_argument("--topics", nargs="+", help="publish only these topics")
    p.add_argument("--wait-s", type=float, default=0.0, metavar="S",
                   help="wait this long after creating the publishers (discovery) before playing")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    return p


def playable_topics(mcap: McapLog, wanted: Sequence[str] | None = None
                    ) -> tuple[dict[str, str], dict[str, str]]:
    """(topic -> type of the topics with an rclpy class, topic -> why the others are not)."""
    topics = mcap.topics()
    missing = [t for t in wanted or () if t not in topics]
    if missing:
        raise ValueError(f"{mcap.path}: no topic {missing}; it has {sorted(topics)}")
    play, skip = {}, {}
    for topic, info in topics.items():
        if wanted and topic not in wanted:
            continue
        try:
            message_class(info.schema)
            play[topic] = info.schema
        except (ImportError, ValueError) as exc:
            skip[topic] = str(exc)
    return play, skip


def play(mcap: McapLog, types: dict[str, str], pubs: dict, clock_pub, rate: float,
         restamp: bool = False, sent: Counter[str] | None = None) -> int:
    """One pass over the log: each message of `types` published by `pubs[topic]` at its log
    time / rate after the first (and /clock by `clock_pub`, if given). With `restamp`, a
    message's top-level header.stamp (and /clock) is the wall time it is published at, one
    stamp per recorded instant (see the module doc). Returns this pass's count; `sent`, the
    caller's, counts each message published under "messages", so an error of the log
    (truncated, corrupt) leaves it saying how many went out before it."""
    sent = Counter() if sent is None else sent
    before = sent["messages"]
    start_wall, start_log = None, None
    instant, wall_stamp = None, 0.0  # the log time last restamped, and its wall stamp
    for record in mcap.records(topics=list(types)):
        log_ns = record.message.log_time
        if start_wall is None:
            start_wall, start_log = time.monotonic(), log_ns
        due = start_wall + (log_ns - start_log) * 1e-9 / rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        if not rclpy.ok():
            break
        msg = to_ros(types[record.topic], rc.message_dict(record.decoded))
        stamp_s = log_ns * 1e-9
        if restamp:  # taken after the conversion: the stamp is the publish time
            if log_ns != instant:  # never behind the last one (a loop, a clock step)
                instant, wall_stamp = log_ns, max(time.time(), wall_stamp)
            stamp_s = wall_stamp
            t = rc.stamp_to_ros(wall_stamp)
            headers = [getattr(msg, "header", None)]  # a TFMessage: each transform's header
            headers += [getattr(tr, "header", None) for tr in getattr(msg, "transforms", ())]
            for h in headers:
                if h is not None:
                    h.stamp.sec, h.stamp.nanosec = t["sec"], t["nanosec"]
        if clock_pub is not None:
            clock_pub.publish(to_ros("rosgraph_msgs/msg/Clock",
                                     {"clock": rc.stamp_to_ros(stamp_s)}))
        pubs[record.topic].publish(msg)
        sent["messages"] += 1
    return sent["messages"] - before


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ["drow-play", *argv])
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    if not args.rate > 0:
        print(f"drow-play: error: --rate must be positive, got {args.rate}", file=sys.stderr)
        return 2
    try:
        mcap = McapLog(args.log)
        types, skipped = playable_topics(mcap, args.topics)
    except (OSError, ValueError, McapReadError) as exc:
        print(f"drow-play: error: {one_line(exc)}", file=sys.stderr)
        return 2
    for topic, why in skipped.items():
        print(f"drow-play: {topic} not published: {why}", file=sys.stderr)
    if not types:
        print(f"drow-play: error: {args.log}: no topic with an importable message type",
              file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    node = rclpy.create_node("drow_play")
    sent: Counter[str] = Counter()
    passes = 0
    pubs = {t: node.create_publisher(message_class(ty), t,
                                     STATIC_QOS if t == "/tf_static" else PLAY_QOS)
            for t, ty in types.items()}
    clock_pub = node.create_publisher(Clock, "/clock", PLAY_QOS) if args.clock else None
    try:
        if args.wait_s > 0:
            time.sleep(args.wait_s)
        while True:
            play(mcap, types, pubs, clock_pub, args.rate, args.restamp, sent)
            passes += 1
            if not args.loop or not rclpy.ok():
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, McapReadError) as exc:
        print(f"drow-play: error: {one_line(exc)} (after {sent['messages']} messages "
              f"published)",
              file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if not args.quiet:
        print(f"drow-play: {sent['messages']} messages of {len(types)} topics published in "
              f"{passes} pass(es) from {args.log}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
