"""Annotated scans from any supported source: a DROW split folder, one recording, an MCAP log.

The one place that turns a path into (Scan, Annotations) pairs, for training and evaluation,
and, for temporal models, into each annotated scan's input ranges (past scans re-projected with
odometry, `drow_detect.temporal`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Iterator

import numpy as np

from drow_detect.config import DetectorConfig
from drow_detect.data import ros_convert as rc
from drow_detect.data.drow_dataset import (CSV_SUFFIX, ODOM_SUFFIX, Recording, read_recording,
                                          read_split)
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import McapLog, McapReadError
from drow_detect.data.odometry import OdometryError, OdometryTrack
from drow_detect.poses import IDENTITY, Pose
from drow_detect.scan import Scan
from drow_detect.temporal import ScanHistory

log = logging.getLogger(__name__)

ODOMETRY_SCHEMA = "nav_msgs/msg/Odometry"

StreamItem = tuple[Scan, "Pose | None", "Annotations | None"]
"""One scan of a stream: the scan, the odometry (base) pose at its stamp, its annotations."""

STAMP_TOLERANCE_S = 1e-3
"""An MCAP annotation belongs to the scan whose stamp is within this many seconds."""


PIPELINE_TOPIC_PREFIX = "/drow/"
"""The topics `drow-run` writes beside a log's own (`fusion.replay`): a log that carries them is
a pipeline output, a copy of its input log plus detections and tracks."""


def is_pipeline_output(path: Path) -> bool:
    """Whether the MCAP log at `path` is a `drow-run` output (it has `PIPELINE_TOPIC_PREFIX`
    topics); False where it cannot be read (reading it later says why)."""
    try:
        return any(t.startswith(PIPELINE_TOPIC_PREFIX) for t in McapLog(path).topics())
    except (RuntimeError, ValueError, OSError):
        return False


def mcap_folder(path: Path) -> list[Path]:
    """The MCAP logs of a split folder that holds no DROW recordings (`drow-sim --format
    mcap` writes such folders), sorted; empty for a DROW folder. A `drow-run` output in the
    folder is left out with a warning: it copies an input log, whose scans and labels would
    count twice (a folder of nothing else is a ValueError saying so)."""
    if any(path.glob(f"*{CSV_SUFFIX}")):
        return []
    found = sorted(path.glob("*.mcap"))
    logs = []
    for f in found:
        if is_pipeline_output(f):
            log.warning("%s: left out: a drow-run output (it has %s* topics), a copy of an "
                        "input log; give it by its own path to read it", f, PIPELINE_TOPIC_PREFIX)
            continue
        logs.append(f)
    if found and not logs:
        raise ValueError(f"{path}: every MCAP log in this folder is a drow-run output (it has "
                         f"{PIPELINE_TOPIC_PREFIX}* topics); give one by its own path to read it")
    return logs


def annotated_scans(path: str | Path, scan_topic: str | None = None
                    ) -> Iterator[tuple[Scan, Annotations]]:
    """(scan, annotations) of every annotated scan at `path`, in recording order.

    `path` is a DROW split folder, a `<stem>.bag.csv` recording, an MCAP log with
    `/ground_truth/annotations/<class>` topics (joined to `scan_topic` by stamp), or a folder of
    such logs.
    """
    path = Path(path)
    logs = mcap_folder(path) if path.is_dir() else []
    if logs:
        for f in logs:
            yield from _mcap_annotated_scans(McapLog(f), scan_topic)
    elif path.is_dir():
        for rec in read_split(path):
            yield from rec.annotated_scans()
    elif path.name.endswith(CSV_SUFFIX):
        yield from read_recording(path).annotated_scans()
    elif path.suffix == ".mcap":
        yield from _mcap_annotated_scans(McapLog(path), scan_topic)
    else:
        raise ValueError(f"{path}: not a DROW split folder, a *{CSV_SUFFIX} recording "
                         f"or an .mcap log")


def _mcap_annotated_scans(log: McapLog, scan_topic: str | None
                          ) -> Iterator[tuple[Scan, Annotations]]:
    for scan, _, ann in _mcap_stream(log, scan_topic, None, require_annotations=True):
        if ann is not None:
            yield scan, ann


class _AnnotationJoin:
    """A log's annotations joined to its scans: same laser frame, stamp within
    STAMP_TOLERANCE_S (stamps round-trip through float seconds), each annotation used once. The
    frame keeps one laser's annotations off another laser's scans taken at the same time."""

    def __init__(self, anns: Iterable[tuple[float, str, Annotations]]) -> None:
        by_frame: dict[str, list[tuple[int, Annotations]]] = {}
        for stamp, frame, ann in anns:
            by_frame.setdefault(frame, []).append((rc.stamp_to_ns(stamp), ann))
        self._index = {}
        for frame, rows in by_frame.items():
            rows.sort(key=lambda r: r[0])
            self._index[frame] = (np.array([t for t, _ in rows], dtype=np.int64),
                                  [a for _, a in rows], np.zeros(len(rows), dtype=bool))
        self._frames: set[str] = set()  # the frames of the scans looked up

    def find(self, scan: Scan) -> Annotations | None:
        """The annotations of `scan` (seq: the scan's where it has one), or None."""
        self._frames.add(scan.frame_id)
        got = self._index.get(scan.frame_id)
        if got is None:
            return None
        stamps, anns, used = got
        t, tol = rc.stamp_to_ns(scan.stamp), int(STAMP_TOLERANCE_S * 1e9)
        i = int(np.searchsorted(stamps, t))  # stamps[i - 1] < t <= stamps[i]
        for j in sorted((k for k in (i - 1, i) if 0 <= k < len(stamps)),
                        key=lambda k: abs(int(stamps[k]) - t)):
            if abs(int(stamps[j]) - t) <= tol and not used[j]:
                used[j] = True
                return Annotations(scan.seq if scan.seq is not None else anns[j].seq,
                                   anns[j].centres)
        return None

    def unmatched(self) -> int:
        """Annotations of the scans' laser frames that no scan took (another laser's frame is
        that laser's business)."""
        return sum(int((~self._index[f][2]).sum()) for f in self._frames if f in self._index)


def _mcap_stream(log: McapLog, scan_topic: str | None, odometry: OdometryTrack | None,
                 require_annotations: bool = False) -> Iterator[StreamItem]:
    """Every scan of the topic with its odometry pose and (joined by laser frame and stamp)
    annotations.

    A truncated or corrupt log yields its scans up to the damage and then raises (as
    `McapLog.scans`): the annotations read before the damage are joined to them, so a cut
    log's readable scans are not lost to its annotation topics."""
    anns: list[tuple[float, str, Annotations]] = []
    damaged: McapReadError | None = None
    try:
        anns.extend(log.annotations())
    except McapReadError as exc:
        damaged = exc
    if not anns and require_annotations and damaged is None:
        raise ValueError(f"{log.path}: no /ground_truth/annotations/<class> topics")
    join = _AnnotationJoin(anns)
    for scan in log.scans(scan_topic):
        yield scan, (odometry.at(scan.stamp) if odometry is not None else None), join.find(scan)
    if damaged is not None:
        raise damaged
    if join.unmatched():
        raise ValueError(f"{log.path}: {join.unmatched()} annotated stamps match no scan "
                         f"on topic {scan_topic or log.scan_topics()}")


# -- scan streams with odometry (temporal models) ----------------------------------------------


def recording_odometry(rec: Recording) -> OdometryTrack:
    """The odometry of a DROW recording (its `.odom2`), or an error naming the missing file."""
    where = rec.csv_path.with_name(rec.csv_path.name[: -len(".csv")] + ODOM_SUFFIX)
    if rec.odometry is None or len(rec.odometry) == 0:
        raise OdometryError(f"{where}: a temporal model needs the recording's odometry, and "
                            f"this file is missing or empty")
    return OdometryTrack.from_drow(rec.odometry, str(where))


def mcap_odometry(log: McapLog, topic: str | None = None) -> OdometryTrack:
    """The `nav_msgs/Odometry` poses of `topic` (default: the log's only Odometry topic)."""
    topics = [t for t, info in log.topics().items() if info.schema == ODOMETRY_SCHEMA]
    if topic is None:
        if len(topics) != 1:
            raise OdometryError(f"{log.path}: a temporal model needs odometry; choose an "
                                f"Odometry topic, the file has {topics or 'none'}")
        topic = topics[0]
    elif topic not in topics:
        raise OdometryError(f"{log.path}: no Odometry topic '{topic}'; Odometry topics: "
                            f"{topics or 'none'}")
    poses = list(log.odometry(topic))
    return OdometryTrack([p.stamp for p in poses], [(p.x, p.y, p.phi) for p in poses],
                         f"{log.path} topic {topic}")


def recording_stream(rec: Recording, with_odometry: bool, stationary: bool = False
                     ) -> Iterator[StreamItem]:
    """Every scan of a DROW recording with its odometry pose (None unless `with_odometry`;
    the origin throughout when `stationary`)."""
    odom = (None if not with_odometry else Stationary() if stationary
            else recording_odometry(rec))
    for scan in rec.scans():
        yield (scan, odom.at(scan.stamp) if odom is not None else None,
               rec.annotations.get(scan.seq))  # type: ignore[arg-type]


class Stationary:
    """The odometry of a robot that never moves (logs without odometry of a standing robot,
    such as the real labelled recordings): the base at the origin at every stamp."""

    def at(self, stamp: float) -> Pose:
        return IDENTITY


def scan_streams(path: str | Path, with_odometry: bool, scan_topic: str | None = None,
                 odom_topic: str | None = None, require_annotations: bool = False,
                 stationary: bool = False) -> Iterator[Iterator[StreamItem]]:
    """One stream per recording at `path` (a DROW split folder or recording, an MCAP log): every
    scan in order, with its odometry pose when `with_odometry` (the origin throughout when
    `stationary`) and its annotations if any (an MCAP log without annotation topics is an
    error with `require_annotations`)."""
    path = Path(path)
    logs = mcap_folder(path) if path.is_dir() else []
    if logs:
        for f in logs:
            yield from scan_streams(f, with_odometry, scan_topic, odom_topic, require_annotations,
                                    stationary)
    elif path.is_dir():
        for rec in read_split(path):
            yield recording_stream(rec, with_odometry, stationary)
    elif path.name.endswith(CSV_SUFFIX):
        yield recording_stream(read_recording(path), with_odometry, stationary)
    elif path.suffix == ".mcap":
        log = McapLog(path)
        odom = (None if not with_odometry else Stationary() if stationary
                else mcap_odometry(log, odom_topic))
        yield _mcap_stream(log, scan_topic, odom, require_annotations)  # type: ignore[arg-type]
    else:
        raise ValueError(f"{path}: not a DROW split folder, a *{CSV_SUFFIX} recording "
                         f"or an .mcap log")


def stream_inputs(stream: Iterable[StreamItem], config: DetectorConfig,
                  want: Callable[[Scan, Annotations | None], bool] | None = None
                  ) -> Iterator[tuple[Scan, Annotations | None, np.ndarray]]:
    """(scan, annotations, input ranges (T, N)) along one stream (`ScanHistory`); base poses
    become laser poses through `temporal.laser_mount`. Only the scans `want` picks (default:
    the annotated ones); the others only feed the history."""
    t_cfg, pad = config.temporal, config.cutout.padding_depth
    history = ScanHistory(t_cfg)
    for scan, pose, ann in stream:
        wanted = ann is not None if want is None else want(scan, ann)
        if t_cfg.scans == 1:
            if wanted:
                yield scan, ann, scan.filled(pad)[None]
            continue
        if pose is None:
            raise OdometryError(f"scan at stamp {scan.stamp:.6f}: a temporal model needs its "
                                f"odometry pose")
        ch = history.step(scan, pose, pad, inputs=wanted, base=True)
        if wanted:
            yield scan, ann, ch  # type: ignore[misc]


def annotated_inputs(path: str | Path, config: DetectorConfig, scan_topic: str | None = None,
                     odom_topic: str | None = None, stationary: bool = False
                     ) -> Iterator[tuple[Scan, Annotations, np.ndarray]]:
    """(scan, annotations, input ranges (T, N)) of every annotated scan at `path`, in order;
    odometry is read only for temporal models."""
    for stream in scan_streams(path, config.temporal.scans > 1, scan_topic, odom_topic,
                               stationary=stationary,
                               require_annotations=True):
        yield from stream_inputs(stream, config)  # type: ignore[misc]
