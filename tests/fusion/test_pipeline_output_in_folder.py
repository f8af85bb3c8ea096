"""A `drow-run` output beside its input log in a split folder is not read as a second log: it
copies the input's scans and labels, which would count twice in `drow-eval`, `compare`,
`tune` and training."""

import logging

import numpy as np
import pytest

from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import POSE_ARRAY, McapLogWriter
from drow_detect.data.sources import PIPELINE_TOPIC_PREFIX, annotated_scans, mcap_folder
from drow_detect.scan import Scan
from fusion import messages, replay


def _log(path, pipeline_output: bool) -> None:
    with McapLogWriter(path) as w:
        for k in range(3):
            t = 10.0 + 0.1 * k
            w.write_scan("/scan", Scan.drow(np.full(450, 5.0), seq=k, stamp=t, frame_id="laser"))
            w.write_annotations(t, "laser", Annotations(k, {"person": [(2.0, 0.0)]}))  # (r, phi)
            if pipeline_output:
                w.write(replay.TRACK_POSES_TOPIC, POSE_ARRAY,
                        {"header": {"stamp": {"sec": 10, "nanosec": 0}, "frame_id": "odom"},
                         "poses": []}, t)


def test_drow_run_output_is_left_out_of_a_folder_with_a_warning(tmp_path, caplog):
    _log(tmp_path / "a.mcap", pipeline_output=False)
    _log(tmp_path / "a_tracked.mcap", pipeline_output=True)
    with caplog.at_level(logging.WARNING):
        assert mcap_folder(tmp_path) == [tmp_path / "a.mcap"]
    assert "a_tracked.mcap: left out: a drow-run output" in caplog.text
    assert len(list(annotated_scans(tmp_path))) == 3  # not 6
    assert len(list(annotated_scans(tmp_path / "a_tracked.mcap"))) == 3  # by its own path: read


def test_a_folder_of_drow_run_outputs_alone_says_so(tmp_path):
    _log(tmp_path / "a_tracked.mcap", pipeline_output=True)
    with pytest.raises(ValueError, match="every MCAP log in this folder is a drow-run output"):
        mcap_folder(tmp_path)


def test_the_pipeline_topics_are_the_ones_drow_run_and_the_node_always_wrote():
    """One definition (fusion.messages) for drow-run and drow-node (tests/ros checks the node's
    publishers), each under the prefix that marks a pipeline output."""
    assert (messages.TRACKS_TOPIC, messages.TRACK_POSES_TOPIC, messages.TRACK_MARKERS_TOPIC,
            messages.DETECTIONS_PREFIX) == ("/drow/tracks", "/drow/tracks/poses",
                                            "/drow/tracks/markers", "/drow/detections")
    assert replay.TRACKS_TOPIC is messages.TRACKS_TOPIC
    assert all(t.startswith(PIPELINE_TOPIC_PREFIX) for t in (
        messages.TRACKS_TOPIC, messages.TRACK_POSES_TOPIC, messages.TRACK_MARKERS_TOPIC,
        messages.DETECTIONS_PREFIX))
    # one slash between the prefix and the laser's topic, whether the topic has one or not
    assert messages.detections_topic("/scan") == "/drow/detections/scan"
    assert messages.detections_topic("front_laser/scan") == "/drow/detections/front_laser/scan"
