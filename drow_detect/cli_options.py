"""Command-line options shared by the commands that run a detector on data (no torch import)."""

from __future__ import annotations

import argparse
import math
from typing import Any


def at_least_one(text: str) -> int:
    """argparse type: an integer >= 1 (a count of scans, pairs, ...)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def finite_number(text: str) -> float:
    """argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def positive_number(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def add_temporal_arguments(p: argparse.ArgumentParser) -> None:
    """The options of temporal models (and of `drow-detect --poses`): the odometry topic and the
    laser's mount on the base."""
    p.add_argument("--odom-topic", default=None,
                   help="temporal models, drow-detect --poses: the Odometry topic of an MCAP "
                        "log (needed if it has several)")
    p.add_argument("--laser-mount", type=float, nargs=3, metavar=("X", "Y", "YAW"),
                   help="temporal models, drow-detect --poses: the laser's pose on the robot "
                        "base (m, m, rad), replacing the model's temporal.laser_mount")
    p.add_argument("--stationary", action="store_true",
                   help="temporal models, drow-detect --poses: the robot stood still and the "
                        "log has no odometry (the real labelled recordings): the base is at the "
                        "origin throughout")


def apply_temporal_arguments(detector: Any, args: argparse.Namespace) -> Any:
    """`detector` (a `drow_detect.detector.Detector`) with the mount of `--laser-mount`, if given."""
    if getattr(args, "laser_mount", None) is None:
        return detector
    return detector.with_laser_mount(tuple(args.laser_mount))
