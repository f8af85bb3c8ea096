"""Read and write ROS 2 MCAP logs (LaserScan, Odometry, TF, ground truth) without a ROS install.

Reading streams messages chunk by chunk in file order, so large logs never sit in memory: by the
summary's chunk index when the summary passes its CRC, else (a truncated file) record by record.
A truncated or corrupt file yields every message that could be read and then raises
`McapReadError` naming the file and how far it got; a file whose summary promises more messages
than could be read also raises.
"""

from __future__ import annotations

import logging
import math
import struct
import zlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Iterable, Iterator

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from drow_detect.data import ros_convert as rc
from drow_detect.data.ground_truth import CLASSES, Annotations, GtFrame
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.data.ros_msgdefs import message_definition
from drow_detect.scan import Scan

log = logging.getLogger(__name__)

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"


@dataclass(frozen=True)
class LogRecord:
    """One message of a log as stored, and decoded (None where not asked for)."""

    topic: str
    schema: Schema | None
    channel: Channel
    message: Message  # log_time, publish_time, sequence, data (the CDR bytes)
    decoded: Any


class _Decoders:
    """ROS 2 CDR decoders per channel, made on first use."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._by_channel: dict[int, Any] = {}

    def decode(self, schema: Schema | None, channel: Channel, message: Message) -> Any:
        if channel.id not in self._by_channel:
            self._by_channel[channel.id] = self._factory.decoder_for(channel.message_encoding,
                                                                     schema)
        decoder = self._by_channel[channel.id]
        if decoder is None:
            raise McapError(f"topic {channel.topic}: no decoder for encoding "
                            f"'{channel.message_encoding}'")
        return decoder(message.data)


MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes every MCAP file starts (and ends) with."""


class McapReadError(RuntimeError):
    """An MCAP file could not be read to its end; the message names the file and position."""


@dataclass(frozen=True)
class TopicInfo:
    schema: str
    count: int | None  # None when the file has no summary (e.g. truncated)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose at a stamp: frame `child` in frame `parent` (x, y metres, phi radians)."""

    stamp: float
    parent: str
    child: str
    x: float
    y: float
    phi: float
    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


def odometry_pose(m: Any) -> Pose2D:
    """A decoded `nav_msgs/Odometry` as a planar pose with twist."""
    tw = m.twist.twist
    return Pose2D(rc.stamp_from_ros(m.header.stamp), m.header.frame_id, m.child_frame_id,
                  m.pose.pose.position.x, m.pose.pose.position.y,
                  rc.yaw_from_quaternion(m.pose.pose.orientation),
                  tw.linear.x, tw.linear.y, tw.angular.z)


def transform_poses(m: Any) -> list[Pose2D]:
    """A decoded `tf2_msgs/TFMessage` as planar poses (parent -> child)."""
    out = []
    for t in m.transforms:
        tr = t.transform
        out.append(Pose2D(rc.stamp_from_ros(t.header.stamp), t.header.frame_id,
                          t.child_frame_id, tr.translation.x, tr.translation.y,
                          rc.yaw_from_quaternion(tr.rotation)))
    return out


def _summary_crc_ok(f: Any) -> bool:
    """Whether the footer's summary CRC (0: none written) matches the summary section: the
    reader checks the chunks' CRCs, not the summary's, whose topics and counts a flipped byte
    could change."""
    size = f.seek(0, 2)
    f.seek(size - 8 - 29)  # the footer record (29 bytes) before the closing magic (8)
    footer = f.read(29)
    summary_start, _, summary_crc = struct.unpack("<QQI", footer[9:])
    if summary_crc == 0 or summary_start == 0:
        return True
    f.seek(summary_start)
    return zlib.crc32(f.read(size - 12 - summary_start)) == summary_crc


class McapLog:
    """A ROS 2 MCAP log on disk, read lazily."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():  # FileNotFoundError: what every caller catches for a missing log
            raise FileNotFoundError(f"{self.path}: is a folder; give the path of one MCAP log")
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such MCAP file")
        self._summary = None
        self._summary_corrupt = False
        with self.path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(max(f.seek(0, 2) - len(MCAP_MAGIC), 0))
            ends = f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
        if not head:
            raise McapReadError(f"{self.path}: empty file (0 bytes), not an MCAP log")
        if head != MCAP_MAGIC[:len(head)]:  # a shorter prefix of the magic: truncated, below
            raise McapReadError(f"{self.path}: not an MCAP file (it starts with {head!r}, "
                                f"not the MCAP magic {MCAP_MAGIC!r})")
        if not ends:  # no footer to seek the summary by: do not read a chunk's bytes as one
            log.warning("%s: does not end with the MCAP magic: truncated (or still being "
                        "written); reading what is there by streaming", self.path)
            return
        try:
            with self.path.open("rb") as f:
                summary = SeekingReader(f).get_summary()
                if summary is not None and not _summary_crc_ok(f):
                    self._summary_corrupt = True
                    raise McapError("the summary section fails its CRC (corrupt)")
                self._summary = summary
        except (McapError, struct.error, ValueError, OSError) as exc:
            log.warning("%s: no readable summary (%s); reading by streaming", self.path, exc)
            return
        if self._summary is None:
            log.warning("%s: file has no summary section: it may be truncated", self.path)

    # -- discovery ------------------------------------------------------------------------

    def topics(self) -> dict[str, TopicInfo]:
        """Topic -> schema name and message count (counted by streaming if no summary)."""
        s = self._summary
        if s is not None and s.statistics is not None:
            counts = s.statistics.channel_message_counts
            return {c.topic: TopicInfo(s.schemas[c.schema_id].name if c.schema_id in s.schemas
                                       else "", counts.get(cid, 0))
                    for cid, c in sorted(s.channels.items())}
        schemas: dict[str, str] = {}
        try:
            for r in self._stream(None, decode=False):
                schemas.setdefault(r.topic, r.schema.name if r.schema else "")
        except McapReadError as exc:  # truncated: report the topics seen before the end
            if not schemas:
                raise
            log.warning("%s", exc)
        return {t: TopicInfo(schemas[t], None) for t in schemas}

    def scan_topics(self) -> list[str]:
        return [t for t, info in self.topics().items() if info.schema == LASER_SCAN]

    # -- generic streaming ----------------------------------------------------------------

    def _stream(self, topics: Iterable[str] | None, decode: bool | frozenset[str] = True
                ) -> Iterator[LogRecord]:
        """Every message of `topics` (None: all) in file order; `decode`: all, none, or the
        topics in the set (the others' `decoded` is None)."""
        wanted = None if topics is None else set(topics)
        n = 0
        per_topic: Counter[str] = Counter()
        with self.path.open("rb") as f:
            try:
                if self._summary is not None and self._summary.chunk_indexes:
                    it = self._indexed_messages(f, wanted)
                else:
                    reader = NonSeekingReader(f, validate_crcs=True)
                    it = reader.iter_messages(topics=wanted, log_time_order=False)
                decoders = _Decoders()
                for schema, channel, message in it:
                    n += 1
                    per_topic[channel.topic] += 1
                    want = decode if isinstance(decode, bool) else channel.topic in decode
                    yield LogRecord(channel.topic, schema, channel, message,
                                    decoders.decode(schema, channel, message) if want else None)
            except Exception as exc:  # noqa: BLE001 - decompression, CRC, struct, CDR errors
                raise McapReadError(
                    f"{self.path}: truncated or corrupt after {n} messages "
                    f"(at byte {f.tell()} of {self.path.stat().st_size}): "
                    f"{type(exc).__name__}: {str(exc) or 'unexpected end of file'}") from exc
        self._check_complete(wanted, per_topic)

    def _indexed_messages(self, f: Any, wanted: set[str] | None
                          ) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """(schema, channel, message) of every chunk the summary (whose CRC matched) indexes,
        one chunk at a time in file order, each chunk CRC-checked. Reading by the index, not
        by streaming, means a chunk whose record header is corrupt (an opcode a streaming
        reader skips as unknown, a length that swallows the next chunk) is an error, never a
        chunk silently dropped with the later scans renumbered."""
        s = self._summary
        assert s is not None
        for index in sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(index.chunk_start_offset)
            stream = ReadDataStream(f)
            if stream.read1() != Opcode.CHUNK:
                raise McapError(f"no chunk record at byte {index.chunk_start_offset}")
            stream.read8()
            for record in breakup_chunk(Chunk.read(stream), validate_crc=True):
                if not isinstance(record, Message):
                    continue
                channel = s.channels[record.channel_id]
                if wanted is not None and channel.topic not in wanted:
                    continue
                yield s.schemas.get(channel.schema_id), channel, record

    def _check_complete(self, wanted: set[str] | None, got: Counter[str]) -> None:
        s = self._summary
        if s is None or s.statistics is None:
            what = ("summary section fails its CRC (the file is corrupt)" if self._summary_corrupt
                    else "no summary section (the file is truncated)")
            raise McapReadError(f"{self.path}: {what}; read {sum(got.values())} messages "
                                f"before its end")
        for cid, ch in s.channels.items():
            if wanted is not None and ch.topic not in wanted:
                continue
            expected = s.statistics.channel_message_counts.get(cid, 0)
            if got[ch.topic] < expected:
                raise McapReadError(f"{self.path}: topic {ch.topic}: summary lists {expected} "
                                    f"messages, only {got[ch.topic]} could be read (corrupt?)")

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """(topic, log_time_ns, decoded message) in file order."""
        for r in self._stream(topics):
            yield r.topic, r.message.log_time, r.decoded

    def records(self, topics: Iterable[str] | None = None,
                decode: bool | Iterable[str] = True) -> Iterator[LogRecord]:
        """Every message as stored (schema, channel, bytes, times) in file order, decoded
        where `decode` says (True, False, or the topics to decode): what a faithful copy
        (`McapLogWriter.copy`) needs without re-encoding."""
        yield from self._stream(topics, decode if isinstance(decode, bool)
                                else frozenset(decode))

    # -- typed readers --------------------------------------------------------------------

    def resolve_scan_topic(self, topic: str | None) -> str:
        """`topic` if it is a LaserScan topic of the file, or the file's only LaserScan topic
        for None; else a ValueError naming the file and the LaserScan topics it has."""
        scan_topics = self.scan_topics()
        if self._summary is None and (topic not in scan_topics if topic is not None
                                      else not scan_topics):
            # No summary: the topics are those of the part before the damage, not the file's.
            wanted = f"LaserScan topic '{topic}'" if topic is not None else "LaserScan topic"
            raise McapReadError(f"{self.path}: no {wanted} in the part that could be read (no "
                                f"readable summary section: the file is truncated or corrupt); "
                                f"LaserScan topics there: {scan_topics or 'none'}")
        if topic is None:
            if len(scan_topics) != 1:
                raise ValueError(f"{self.path}: choose a LaserScan topic; the file has "
                                 f"{scan_topics or 'none'}")
            return scan_topics[0]
        if topic not in scan_topics:
            raise ValueError(f"{self.path}: no LaserScan topic '{topic}'; "
                             f"LaserScan topics: {scan_topics or 'none'}")
        return topic

    def scans(self, topic: str | None = None) -> Iterator[Scan]:
        """Scans of one LaserScan topic, `seq` = index on that topic."""
        topic = self.resolve_scan_topic(topic)
        for i, (_, _, msg) in enumerate(self.messages([topic])):
            try:
                yield Scan.from_ros(msg, seq=i)
            except ValueError as exc:
                raise ValueError(f"{self.path}: topic {topic}, message {i}: {exc}") from None

    def odometry(self, topic: str) -> Iterator[Pose2D]:
        """`nav_msgs/Odometry` messages as planar poses with twist."""
        for _, _, m in self.messages([topic]):
            yield odometry_pose(m)

    def transforms(self, topics: Iterable[str] = ("/tf", "/tf_static")) -> Iterator[Pose2D]:
        """Every transform of the TF topics present, as planar poses."""
        present = [t for t in topics if t in self.topics()]
        for _, _, m in self.messages(present):
            yield from transform_poses(m)

    def ground_truth(self) -> Iterator[tuple[float, str, GtFrame]]:
        """(stamp, laser frame, GtFrame) from `/ground_truth/objects`."""
        for i, (_, _, m) in enumerate(self.messages([rc.GT_OBJECTS_TOPIC])):
            try:
                frame = rc.decode_ground_truth(m)
            except ValueError as exc:
                raise ValueError(f"{self.path}: topic {rc.GT_OBJECTS_TOPIC}, message {i}: "
                                 f"{exc}") from None
            yield frame

    def region(self) -> Region | None:
        """The labelling region (`/ground_truth/region`, laser frame) or None if the log has none.

        Labels are complete only inside it; a log with several regions is refused (one region
        per recording is the convention)."""
        info = self.topics().get(REGION_TOPIC)
        if info is None:
            return None
        if info.schema != POLYGON_STAMPED:
            raise ValueError(f"{self.path}: topic {REGION_TOPIC} has type {info.schema}, "
                             f"expected {POLYGON_STAMPED}")
        regions = []
        for i, (_, _, m) in enumerate(self.messages([REGION_TOPIC])):
            try:
                regions.append(Region.from_message(m))
            except ValueError as exc:
                raise ValueError(f"{self.path}: topic {REGION_TOPIC}, message {i}: {exc}") from None
        if not regions:
            return None
        first = regions[0]
        for r in regions[1:]:
            if r.frame_id != first.frame_id or not np.array_equal(r.polygon, first.polygon):
                raise ValueError(f"{self.path}: topic {REGION_TOPIC} holds {len(regions)} "
                                 f"different regions; one region per recording is supported")
        return first

    def annotations(self) -> Iterator[tuple[float, str, Annotations]]:
        """Per annotated scan: (stamp, laser frame, Annotations), joined over class topics.

        The seq of each annotation is taken from the ground-truth frame with the same stamp
        when the log has one, else it is the annotated scan's index among annotated scans.
        """
        topics = [t for t in self.topics() if t.startswith(rc.ANNOTATION_TOPIC_PREFIX)]
        if not topics:
            return
        seq_of = {}
        if rc.GT_OBJECTS_TOPIC in self.topics():
            try:
                for st, _, fr in self.ground_truth():
                    seq_of[rc.stamp_to_ns(st)] = fr.seq
            except McapReadError:  # truncated: the pass below yields what precedes the cut,
                pass               # then raises where its own topics end
        pending: dict[int, dict[str, Any]] = {}
        frames: dict[int, str] = {}
        n_classes = len(topics)
        order = 0
        for topic, _, m in self.messages(topics):
            cls = topic[len(rc.ANNOTATION_TOPIC_PREFIX):]
            key = rc.stamp_to_ns(rc.stamp_from_ros(m.header.stamp))
            pending.setdefault(key, {})[cls] = rc.polar_from_xy(rc.decode_pose_array_xy(m))
            frames[key] = m.header.frame_id
            if len(pending[key]) == n_classes:
                centres = pending.pop(key)
                yield key * 1e-9, frames.pop(key), Annotations(seq_of.get(key, order), centres)
                order += 1
        if pending:
            raise McapReadError(f"{self.path}: {len(pending)} annotated scans lack some class "
                                f"topics of {topics}")


class McapLogWriter:
    """Write a ROS 2 MCAP log with standard message types (opens in Foxglove, `ros2 bag play`).

    Every chunk carries the CRC-32 of its content (zstd-compressed), which `McapLog` checks, so a
    flipped byte in a log the project wrote is an error naming the file, never a plausible range.
    """

    def __init__(self, path: str | Path | IO[bytes], chunk_size: int = 1024 * 1024) -> None:
        """`path`: a file to create, or an open binary file (e.g. `outputs.atomic_output`'s),
        which `close` leaves open for its owner."""
        self._owned = isinstance(path, (str, Path))
        if self._owned:
            self.path = Path(path)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("wb")
        else:
            name = getattr(path, "name", None)
            self.path = Path(name if isinstance(name, str) else "<stream>")
            self._file = path
        self._writer = Ros2Writer(self._file, chunk_size=chunk_size, enable_crcs=True)
        self._schemas: dict[str, Any] = {}
        self._raw_schemas: dict[tuple[str, str, bytes], int] = {}
        self._raw_channels: dict[tuple, int] = {}
        self._closed = False

    def __enter__(self) -> "McapLogWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self._closed:
            self._writer.finish()
            if self._owned:
                self._file.close()
            self._closed = True

    def write(self, topic: str, type_name: str, message: dict, stamp: float,
              log_time_ns: int | None = None) -> None:
        """Write one message (a dict of its fields) with log time = `stamp` (or exactly
        `log_time_ns`, to copy a message with its original log time)."""
        if not math.isfinite(stamp):
            raise ValueError(f"{topic}: stamp must be finite, got {stamp}")
        schema = self._schemas.get(type_name)
        if schema is None:
            schema = self._writer.register_msgdef(type_name, message_definition(type_name))
            self._schemas[type_name] = schema
        t = rc.stamp_to_ns(stamp) if log_time_ns is None else int(log_time_ns)
        self._writer.write_message(topic, schema, message, log_time=t, publish_time=t)

    def copy(self, record: LogRecord) -> None:
        """Write `record` as it was stored (its schema, channel metadata, bytes, log and
        publish times, sequence): a faithful copy, without decoding and re-encoding."""
        mcap = self._writer._writer  # the mcap Writer under mcap_ros2's (ROS 2 profile)
        sch = record.schema
        sid = 0
        if sch is not None:
            key = (sch.name, sch.encoding, sch.data)
            if key not in self._raw_schemas:
                self._raw_schemas[key] = mcap.register_schema(sch.name, sch.encoding, sch.data)
            sid = self._raw_schemas[key]
        ch = record.channel
        ckey = (ch.topic, ch.message_encoding, sid, tuple(sorted(ch.metadata.items())))
        if ckey not in self._raw_channels:
            self._raw_channels[ckey] = mcap.register_channel(ch.topic, ch.message_encoding, sid,
                                                             dict(ch.metadata))
        m = record.message
        mcap.add_message(self._raw_channels[ckey], m.log_time, m.data, m.publish_time,
                         m.sequence)

    def write_scan(self, topic: str, scan: Scan) -> None:
        self.write(topic, LASER_SCAN, rc.encode_scan(scan), scan.stamp)

    def write_odometry(self, topic: str, stamp: float, x: float, y: float, phi: float,
                       vx: float = 0.0, vy: float = 0.0, wz: float = 0.0,
                       frame_id: str = "odom", child_frame_id: str = "base_link") -> None:
        msg = {"header": rc.header(stamp, frame_id), "child_frame_id": child_frame_id,
               "pose": {"pose": {"position": {"x": x, "y": y, "z": 0.0},
                                 "orientation": rc.quaternion_from_yaw(phi)},
                        "covariance": [0.0] * 36},
               "twist": {"twist": {"linear": {"x": vx, "y": vy, "z": 0.0},
                                   "angular": {"x": 0.0, "y": 0.0, "z": wz}},
                         "covariance": [0.0] * 36}}
        self.write(topic, ODOMETRY, msg, stamp)

    def write_tf(self, stamp: float, parent: str, child: str, x: float, y: float, phi: float,
                 static: bool = False) -> None:
        msg = {"transforms": [{"header": rc.header(stamp, parent), "child_frame_id": child,
                               "transform": {"translation": {"x": x, "y": y, "z": 0.0},
                                             "rotation": rc.quaternion_from_yaw(phi)}}]}
        self.write("/tf_static" if static else "/tf", TF_MESSAGE, msg, stamp)

    def write_ground_truth(self, stamp: float, frame_id: str, frame: GtFrame) -> None:
        self.write(rc.GT_OBJECTS_TOPIC, MARKER_ARRAY,
                   rc.encode_ground_truth(stamp, frame_id, frame), stamp)

    def write_annotations(self, stamp: float, frame_id: str, annotations: Annotations) -> None:
        for topic, msg in rc.encode_annotations(stamp, frame_id, annotations).items():
            self.write(topic, POSE_ARRAY, msg, stamp)


__all__ = ["LogRecord", "McapLog", "McapLogWriter", "McapReadError", "Pose2D", "TopicInfo", "CLASSES"]
