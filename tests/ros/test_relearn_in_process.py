"""drow-node relearning a laser's frame or beam geometry, in one process (no DDS traffic): the
pipeline adopts what the node relearnt, so the laser's scans are tracked again after
RELEARN_AFTER scans, not after twice as many."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from drow_detect.data.ros_convert import encode_scan
from drow_detect.scan import Scan
from fusion.ros_messages import to_ros
from fusion.ros_node import DrowNode
from fusion.settled import RELEARN_AFTER


def _scan(stamp: float, frame: str, beams: int):
    scan = Scan(np.full(beams, 6.0), np.radians(-112.25), np.radians(224.5) / 449, 0.01, 29.95,
                stamp, frame)
    return to_ros("sensor_msgs/msg/LaserScan", encode_scan(scan))


@pytest.fixture
def node(context):
    n = DrowNode(context=context, parameter_overrides=[
        Parameter("odometry_source", value="stationary"), Parameter("laser_topics",
                                                                    value=["/front"])])
    assert n.trigger_configure() == TransitionCallbackReturn.SUCCESS
    yield n
    n._teardown()
    n.destroy_node()


@pytest.mark.parametrize("odd, kind", [(("odd_frame", 450), "frame"), (("laser", 400), "geometry")])
def test_after_the_node_relearns_a_laser_its_pipeline_tracks_the_next_scan(node, odd, kind):
    n_good = RELEARN_AFTER + 5
    scans = [_scan(10.0, *odd)] + [_scan(10.0 + 0.08 * (i + 1), "laser", 450)
                                   for i in range(n_good)]
    for msg in scans:  # one worker step per scan, as the worker thread takes them
        node._on_scan("/front", msg)
        with node._cv:
            work = node._take()
        node._step(*work)
    changed = "frame_changed" if kind == "frame" else "beam_count_changed"
    assert node.counts[f"{kind}_relearned"] == 1
    assert node.counts[changed] == RELEARN_AFTER - 1
    pipe = node.pipe.counters
    # the odd first scan, then the relearning scan and every one after it
    assert pipe["tracked"] == 1 + (n_good - RELEARN_AFTER + 1), dict(pipe)
    assert pipe[changed] == 0 and pipe[f"{kind}_relearned"] == 0  # adopted, not relearnt again
