"""drow-node publishes a step's tracks (cloud, poses) for every result before it builds any
detections cloud or marker array: the planner's topics never wait on the RViz ones."""

from __future__ import annotations

import numpy as np
import pytest

from drow_detect.scan import Scan
from fusion import ros_node as rn


class _Recorder:
    def __init__(self, topic: str, log: list) -> None:
        self.topic, self.log = topic, log

    def publish(self, msg) -> None:
        self.log.append((self.topic, type(msg).__name__))


def test_tracks_and_poses_of_every_result_go_out_first(context):
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    node = rn.DrowNode(context=context, parameter_overrides=[
        Parameter("odometry_source", value="stationary"), Parameter("laser_topics", value=["/front"]),
        Parameter("reorder_window_s", value=0.0)])
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        ranges = np.full(450, 8.0)
        ranges[200:206] = 2.0  # something to detect
        results = []
        for k in range(2):
            results += node.pipe.scan("/front", Scan.drow(ranges, stamp=10.0 + 0.077 * k))
        results += node.pipe.flush()
        assert len(results) == 2
        log: list = []
        det_topic = rn.detections_topic("/front")
        node._pubs = {t: _Recorder(t, log) for t in (rn.TRACKS_TOPIC, rn.TRACK_POSES_TOPIC,
                                                     rn.TRACK_MARKERS_TOPIC, det_topic)}
        node._publish(results)
        assert [t for t, _ in log] == [rn.TRACKS_TOPIC, rn.TRACK_POSES_TOPIC] * 2 + \
            [det_topic, rn.TRACK_MARKERS_TOPIC] * 2
        assert [c for _, c in log[:2]] == ["PointCloud2", "PoseArray"]
        assert len(node._latency) == 2  # one latency per result, taken with its tracks
    finally:
        node._teardown()
        node.destroy_node()
