"""Annotated scans from any supported source: a DROW split folder, one recording, an MCAP log.

The one place that turns a path into (Scan, Annotations) pairs, for training and evaluation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from drow_detect.data import ros_convert as rc
from drow_detect.data.drow_dataset import CSV_SUFFIX, read_recording, read_split
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import McapLog
from drow_detect.scan import Scan

STAMP_TOLERANCE_S = 1e-3
"""An MCAP annotation belongs to the scan whose stamp is within this many seconds."""


def annotated_scans(path: str | Path, scan_topic: str | None = None
                    ) -> Iterator[tuple[Scan, Annotations]]:
    """(scan, annotations) of every annotated scan at `path`, in recording order.

    `path` is a DROW split folder, a `<stem>.bag.csv` recording, or an MCAP log with
    `/ground_truth/annotations/<class>` topics (joined to `scan_topic` by stamp).
    """
    path = Path(path)
    if path.is_dir():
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
    anns = list(log.annotations())
    if not anns:
        raise ValueError(f"{log.path}: no /ground_truth/annotations/<class> topics")
    stamps = np.array([rc.stamp_to_ns(s) for s, _, _ in anns], dtype=np.int64)
    order = np.argsort(stamps)
    stamps = stamps[order]
    tol = int(STAMP_TOLERANCE_S * 1e9)
    used = np.zeros(len(anns), dtype=bool)
    for scan in log.scans(scan_topic):
        t = rc.stamp_to_ns(scan.stamp)
        i = int(np.searchsorted(stamps, t))
        for j in (i - 1, i):
            if 0 <= j < len(stamps) and abs(int(stamps[j]) - t) <= tol and not used[j]:
                used[j] = True
                ann = anns[order[j]][2]
                yield scan, Annotations(scan.seq if scan.seq is not None else ann.seq,
                                        ann.centres)
                break
    if not used.all():
        raise ValueError(f"{log.path}: {int((~used).sum())} annotated stamps match no scan "
                         f"on topic {scan_topic or log.scan_topics()}")
