"""`drow-eval static-tracks`: confirmed tracks that sit on static structure, per minute.

    drow-eval static-tracks --tracks TRACKS.jsonl [--max-move 0.3] [--out FILE.json]

On a recording without labels (a robot driving along a corridor) a confirmed track whose
position never moves more than `--max-move` metres (0.3 by default, issue 14) from where it was
first reported lies on a wall end, a door frame or furniture: a false track a planner would
avoid for nothing. Reads the tracks JSON Lines of `drow-run --jsonl` or `drow-track` (odom
frame); counts confirmed and coasting tracks, not tentative ones. On a scene with no objects at
all (the real empty room) every track is false: confirmed tracks per minute and the tracks
reported per update (what a planner sees at any moment) are then the false-positive rates.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drow_detect.outputs import atomic_output, check_output_file, report_errors, summary_stream
from drow_track.io_jsonl import read_tracks

REPORTED = ("confirmed", "coasting")


@dataclass(frozen=True)
class StaticTracks:
    """Confirmed tracks over a recording, and those that never moved more than `max_move_m`."""

    duration_s: float
    tracks: int
    static: int
    max_move_m: float
    by_class: dict[str, int]  # static tracks by their last reported class
    reported_per_update: float = float("nan")
    """Confirmed and coasting tracks per record (each processed scan's update), on average:
    on a scene without objects, the false objects a planner sees at any moment."""

    @property
    def static_per_min(self) -> float:
        return self.static / (self.duration_s / 60.0) if self.duration_s > 0 else float("nan")

    @property
    def tracks_per_min(self) -> float:
        return self.tracks / (self.duration_s / 60.0) if self.duration_s > 0 else float("nan")

    def to_json(self) -> dict:
        def finite(x: float) -> float | None:
            return x if np.isfinite(x) else None

        return {"duration_s": self.duration_s, "confirmed_tracks": self.tracks,
                "confirmed_tracks_per_min": finite(self.tracks_per_min),
                "reported_tracks_per_update": finite(self.reported_per_update),
                "static_tracks": self.static,
                "static_tracks_per_min": finite(self.static_per_min),
                "max_move_m": self.max_move_m, "static_by_class": self.by_class}


def static_tracks(records: Iterable[dict], max_move_m: float = 0.3) -> StaticTracks:
    """Count the confirmed tracks of `records` (tracks JSON Lines records, stamp order) whose
    reported positions all stay within `max_move_m` of the first one."""
    if not max_move_m > 0:
        raise ValueError(f"max_move_m must be positive, got {max_move_m}")
    first: dict[int, np.ndarray] = {}
    moved: dict[int, float] = {}
    cls: dict[int, str] = {}
    stamps = []
    reported = 0
    for rec in records:
        stamps.append(float(rec["stamp"]))
        for t in rec["tracks"]:
            if t.get("status") not in REPORTED:
                continue
            reported += 1
            tid, xy = int(t["id"]), np.array([float(t["x"]), float(t["y"])])
            start = first.setdefault(tid, xy)
            moved[tid] = max(moved.get(tid, 0.0), float(np.hypot(*(xy - start))))
            cls[tid] = str(t.get("class", "?"))
    still = [tid for tid, d in moved.items() if d <= max_move_m]
    by_class: dict[str, int] = {}
    for tid in still:
        by_class[cls[tid]] = by_class.get(cls[tid], 0) + 1
    duration = (max(stamps) - min(stamps)) if stamps else 0.0
    return StaticTracks(duration, len(moved), len(still), max_move_m, dict(sorted(by_class.items())),
                        reported / len(stamps) if stamps else float("nan"))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="drow-eval static-tracks", description=__doc__.splitlines()[0])
    p.add_argument("--tracks", required=True, type=Path, help="tracks JSON Lines (odom frame)")
    p.add_argument("--max-move", type=float, default=0.3, metavar="M",
                   help="a track that never moves more than this (m) is static (default 0.3)")
    p.add_argument("--out", type=Path, help="also write the numbers as JSON here")
    args = p.parse_args(argv)

    def body() -> int:
        if args.out is not None:
            check_output_file(args.out, [args.tracks])
        result = static_tracks(read_tracks(args.tracks), args.max_move)
        if args.out is not None:
            with atomic_output(args.out, [args.tracks]) as fp:
                fp.write(json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n")
        print(f"drow-eval static-tracks: {result.static} of {result.tracks} confirmed tracks "
              f"never moved more than {result.max_move_m:g} m over {result.duration_s:.0f} s: "
              f"{result.static_per_min:.1f} per minute {result.by_class}; "
              f"{result.tracks_per_min:.1f} confirmed tracks per minute, "
              f"{result.reported_per_update:.2f} reported per update",
              file=summary_stream(args.out))
        return 0

    return report_errors("drow-eval static-tracks", body, args.out)


if __name__ == "__main__":
    sys.exit(main())
