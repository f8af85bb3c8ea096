"""Detections lines of tracker-side detections, for tests of `drow-track` and its reader.

`drow_track.types.Detection`s (odom frame, class possibly None: then the most probable one is
written) as a line of the one detections schema (`drow_detect.detections_io.ScanDetections`),
written compactly with `drow_track.io_jsonl.write_jsonl`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from drow_detect.detection import Detection as LaserDetection
from drow_detect.detections_io import FIXED_FRAME, ScanDetections
from drow_track.types import Detection


def detection_record(seq: int, stamp: float, dets: Iterable[Detection],
                     frame_id: str = FIXED_FRAME, pose: Sequence[float] | None = None) -> dict:
    """A detections line (as a dict) of `dets`, with the pose of `frame_id` if given."""
    return ScanDetections(seq, stamp, frame_id, tuple(
        LaserDetection(d.x, d.y, d.score,
                       d.cls if d.cls is not None else max(d.probs, key=d.probs.__getitem__),
                       dict(d.probs)) for d in dets),
        None if pose is None else tuple(pose)).to_json()  # type: ignore[arg-type]
